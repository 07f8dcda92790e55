from setuptools import find_packages, setup

package_name = "kbcrane_base"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["fastdds_udp.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=True,
    maintainer="kbcrane developers",
    maintainer_email="kbcrane@example.org",
    description="Node plumbing shared by every kbcrane package.",
    license="Apache-2.0",
)
