from pathlib import Path

from setuptools import find_packages, setup

package_name = "kbcrane_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", sorted(str(p) for p in Path("config").iterdir() if p.is_file())),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="kbcrane developers",
    maintainer_email="kbcrane@example.org",
    description="The crane's files: parameters file, CAN protocol (DBC), demo waypoint list.",
    license="Apache-2.0",
)
