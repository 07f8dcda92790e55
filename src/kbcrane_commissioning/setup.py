from setuptools import find_packages, setup

package_name = "kbcrane_commissioning"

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
    description="Commissioning a crane: identify deadbands, top speeds and natural frequencies (kbcrane identify).",
    license="Apache-2.0",
    entry_points={
        "kbcrane.command": ["identify = kbcrane_commissioning.identify_command:IDENTIFY"],
    },
)
