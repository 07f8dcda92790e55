from setuptools import find_packages, setup

package_name = "kbcrane_sim"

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
    description="Hydraulic-mechanical simulation of the HMF 2020K4 knuckle boom crane, as a library and a real-time node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "kbcrane_sim_node = kbcrane_sim.sim_node:main",
        ],
    },
)
