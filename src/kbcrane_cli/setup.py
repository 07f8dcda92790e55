from setuptools import find_packages, setup

package_name = "kbcrane_cli"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    entry_points={
        "console_scripts": ["kbcrane = kbcrane_cli.main:main"],
    },
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="kbcrane developers",
    maintainer_email="kbcrane@example.org",
    description="The kbcrane command line.",
    license="Apache-2.0",
)
