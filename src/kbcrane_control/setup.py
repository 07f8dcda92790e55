from setuptools import find_packages, setup

package_name = "kbcrane_control"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=True,
    maintainer="kbcrane developers",
    maintainer_email="kbcrane@example.org",
    description="1 kHz P + velocity feed-forward controller with deadband compensation (Jensen et al. 2020, eqs 29, 34) and GA gain tuning.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "kbcrane_control_node = kbcrane_control.control_node:main",
        ],
        "kbcrane.command": ["tune = kbcrane_control.tuning.cli:TUNE"],
    },
)
