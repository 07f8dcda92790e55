from pathlib import Path

from setuptools import setup

package_name = "kbcrane_bringup"
#: The crane's files, as paths relative to this file (what data_files takes), wherever it runs from.
here = Path(__file__).resolve().parent
config_files = sorted(str(p.relative_to(here)) for p in (here / "config").iterdir() if p.is_file())

setup(
    name=package_name,
    version="0.1.0",
    packages=[],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", config_files),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="kbcrane developers",
    maintainer_email="kbcrane@example.org",
    description="The crane's files: parameters file, CAN protocol (DBC), demo waypoint list.",
    license="Apache-2.0",
)
