"""Where the crane's installed files are: the parameters file, the CAN protocol, the demo path.

They live in the ``kbcrane_bringup`` package's ``share/kbcrane_bringup/config/`` and are found
through the ament index (``ament_index_python``), as ROS finds any package's share files: in a
colcon install (after ``source install/setup.bash``) and in the project's venv alike. The PyPI
ROS wheels set no ``AMENT_PREFIX_PATH``; there every package is installed under ``sys.prefix``,
which is searched when the variable is unset. A copy per crane is passed with ``--params FILE``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

#: The package that holds the crane's files.
BRINGUP_PACKAGE = "kbcrane_bringup"
#: The default crane's ROS 2 parameters file (the HMF 2020K4 of the paper).
CRANE_FILE = "hmf2020k4.yaml"
#: The CAN protocol of the I/O module (frames, signals, scaling).
DBC_FILE = "kbcrane_io.dbc"
#: The demo waypoint list (the sim demo, the tuner, the closed-loop tests).
DEMO_PATH_FILE = "demo_path.yaml"


class ShareFileError(FileNotFoundError):
    """An installed file of the crane was not found; the message says where it was looked for."""


def package_share(package: str) -> Path:
    """``share/<package>`` of an installed ROS package (ament index; ``sys.prefix`` when
    ``AMENT_PREFIX_PATH`` is unset, as in a venv with the PyPI ROS wheels).

    :raises ShareFileError: the package is not installed in any prefix searched.
    """
    if not os.environ.get("AMENT_PREFIX_PATH"):
        os.environ["AMENT_PREFIX_PATH"] = sys.prefix
    try:
        return Path(get_package_share_directory(package))
    except PackageNotFoundError as exc:
        searched = os.environ.get("AMENT_PREFIX_PATH", "")
        raise ShareFileError(
            f"package '{package}' is not installed (searched AMENT_PREFIX_PATH={searched}); "
            "source install/setup.bash or run scripts/setup.sh"
        ) from exc


def config_file(name: str) -> Path:
    """``share/kbcrane_bringup/config/<name>``.

    :raises ShareFileError: not installed, or no such file there.
    """
    path = package_share(BRINGUP_PACKAGE) / "config" / name
    if not path.is_file():
        raise ShareFileError(f"{path} does not exist (kbcrane_bringup installed without it?)")
    return path


def default_crane_file() -> Path:
    """The default crane's parameters file (``--params FILE`` gives another crane's)."""
    return config_file(CRANE_FILE)


def default_dbc_file() -> Path:
    """The CAN protocol file the hw node, the emulator and the CAN tools read by default."""
    return config_file(DBC_FILE)


def demo_path_file() -> Path:
    """The demo waypoint list (``start`` and ``waypoints``, kbcrane_path.waypoints_file's YAML)."""
    return config_file(DEMO_PATH_FILE)
