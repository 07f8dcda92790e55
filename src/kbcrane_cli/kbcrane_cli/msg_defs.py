"""Complete ROS 2 message definitions (``ros2msg`` schema text) from the installed .msg files.

MCAP files in the ``ros2`` profile carry, per channel, the schema of the message type as the
*complete* definition: the type's own .msg text first, then every type it uses (recursively),
each after a line of 80 ``=`` and a ``MSG: pkg/msg/Type`` line (rosbag2's
docs/message_definition_encoding.md). That is what Foxglove, rosbag2 and ``mcap_ros2`` decode.

The .msg files are found through the ament index (``share/<pkg>/msg/<Type>.msg``), which in
this project's venv holds both the PyPI wheels' std types and the built ``kbcrane_msgs``.
No rclpy needed.
"""

from __future__ import annotations

import os
import re
import sys
from functools import cache
from pathlib import Path

SEPARATOR = "=" * 80

#: Field types that are not messages (rosidl primitive types).
PRIMITIVES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)


class MessageDefinitionError(LookupError):
    """A .msg file for a type (or one of its field types) is not installed."""


def normalize_type(type_name: str) -> tuple[str, str]:
    """``"pkg/msg/Type"`` or ``"pkg/Type"`` -> ``("pkg", "Type")``."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise MessageDefinitionError(f"not a message type name: {type_name!r} (expected pkg/msg/Type)")


def type_name_of(msg_class: type) -> str:
    """``sensor_msgs.msg.JointState`` -> ``"sensor_msgs/msg/JointState"``."""
    module = msg_class.__module__.split(".")[0]
    return f"{module}/msg/{msg_class.__name__}"


def _prefixes() -> list[Path]:
    """Install prefixes to search: ``AMENT_PREFIX_PATH`` (set by a sourced ROS), else the venv.

    The PyPI wheels' bootstrapper does not set ``AMENT_PREFIX_PATH``; there every package
    (wheels and the venv-built ``kbcrane_msgs``) is installed under ``sys.prefix``.
    """
    env = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return env + [Path(sys.prefix)]


@cache
def msg_file(package: str, name: str) -> Path:
    """Path of an installed ``<prefix>/share/<package>/msg/<name>.msg``.

    :raises MessageDefinitionError: naming the type and the prefixes searched.
    """
    prefixes = _prefixes()
    for prefix in prefixes:
        # The ament index marker says the package is installed in this prefix.
        marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / package
        path = prefix / "share" / package / "msg" / f"{name}.msg"
        if path.is_file() and (marker.exists() or prefix == Path(sys.prefix)):
            return path
    searched = ", ".join(str(p) for p in prefixes)
    raise MessageDefinitionError(f"no share/{package}/msg/{name}.msg for {package}/msg/{name} in {searched}")


_FIELD = re.compile(r"^\s*([A-Za-z_][\w/]*)(?:<=\d+)?(?:\[[^\]]*\])?\s+\w")


def field_types(text: str, package: str) -> list[tuple[str, str]]:
    """Message types the fields of a .msg text use, as ``(pkg, Type)``, in order of appearance.

    Constants (``uint8 IDLE=0``) are primitives and skipped; ``Header`` alone means
    ``std_msgs/Header`` (the rosidl rule); a bare ``Type`` means the same package.
    """
    found: list[tuple[str, str]] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0]
        m = _FIELD.match(line)
        if not m:
            continue
        base = m.group(1)
        if base in PRIMITIVES:
            continue
        if "/" in base:
            dep = normalize_type(base)
        elif base == "Header":
            dep = ("std_msgs", "Header")
        else:
            dep = (package, base)
        if dep not in found:
            found.append(dep)
    return found


@cache
def complete_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of a message type: its .msg and all dependencies.

    :param type_name: ``"kbcrane_msgs/msg/ActuatorSetpoint"`` (or ``pkg/Type``).
    :raises MessageDefinitionError: when a .msg file is missing.
    """
    package, name = normalize_type(type_name)
    top = msg_file(package, name).read_text(encoding="utf-8").rstrip("\n")
    parts = [top]
    seen = {(package, name)}
    queue = field_types(top, package)
    while queue:  # breadth first, each type once, as rosbag2 does
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        text = msg_file(*dep).read_text(encoding="utf-8").rstrip("\n")
        parts.append(f"{SEPARATOR}\nMSG: {dep[0]}/msg/{dep[1]}\n{text}")
        queue.extend(d for d in field_types(text, dep[0]) if d not in seen)
    return "\n".join(parts) + "\n"
