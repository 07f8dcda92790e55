from setuptools import find_packages, setup

package_name = "kbcrane_view"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # The page, its script and the Foxglove layout ship inside the Python package (found with
    # importlib.resources): pip's editable install leaves out data_files, package_data works in
    # the venv and a colcon install alike.
    package_data={package_name: ["web/*.html", "web/*.js", "web/*.css", "web/*.json"]},
    include_package_data=True,
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        # the Foxglove layout also where ROS users look for a package's files (colcon install)
        ("share/" + package_name, ["kbcrane_view/web/kbcrane_layout.json"]),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=False,
    maintainer="kbcrane developers",
    maintainer_email="kbcrane@example.org",
    description="kbcrane view: the crane live, as a Foxglove WebSocket server and an offline web page.",
    license="Apache-2.0",
    entry_points={
        "kbcrane.command": ["view = kbcrane_view.command:VIEW"],
    },
)
