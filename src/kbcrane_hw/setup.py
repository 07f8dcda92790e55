from setuptools import find_packages, setup

package_name = "kbcrane_hw"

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
    description="CAN hardware interface of kbcrane (python-can + DBC), a CAN-side I/O emulator and bring-up tools.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "kbcrane_hw_node = kbcrane_hw.hw_node:main",
            "kbcrane_can_emulator = kbcrane_hw.emulator:main",
            "kbcrane_can_probe = kbcrane_hw.probe:main",
            "kbcrane_jog = kbcrane_hw.jog:main",
        ],
    },
)
