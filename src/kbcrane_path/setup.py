from setuptools import find_packages, setup

package_name = "kbcrane_path"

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
    description="Actuator-space point-to-point path generator (Jensen et al. 2020, eqs 18-28) and its node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "kbcrane_path_node = kbcrane_path.path_node:main",
        ],
        "kbcrane.command": ["plan = kbcrane_path.plan_command:PLAN"],
    },
)
