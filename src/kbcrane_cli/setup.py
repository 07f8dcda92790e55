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
        # kbcrane's own subcommands, in the group any package adds its own to (kbcrane_base.command).
        "kbcrane.command": [
            "move = kbcrane_cli.goal_commands:MOVE",
            "stop = kbcrane_cli.goal_commands:STOP",
            "status = kbcrane_cli.goal_commands:STATUS",
            "estop = kbcrane_cli.goal_commands:ESTOP",
            "reset-estop = kbcrane_cli.goal_commands:RESET_ESTOP",
            "echo = kbcrane_cli.echo_command:ECHO",
            "record = kbcrane_cli.record_command:RECORD",
            "plot = kbcrane_cli.plot_command:PLOT",
            "param = kbcrane_cli.param_command:PARAM",
        ],
    },
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=True,
    maintainer="kbcrane developers",
    maintainer_email="kbcrane@example.org",
    description="The kbcrane command line.",
    license="Apache-2.0",
)
