"""Read a ROS 2 parameters file without ROS, for the cores, tests, the tuner and the tools.

The nodes get the same values from rcl (``--params-file``); this reader gives the
ROS-free code exactly what a node named ``node_name`` would see: the ``/**`` section merged
with the node's own section (node values win), as in rcl's wildcard matching.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from kbcrane_base.share import default_crane_file


class ParamsFileError(ValueError):
    """The parameters file is missing, not YAML, or not in the ROS 2 parameters layout."""


def _section(doc: dict[str, Any], key: str, path: Path) -> dict[str, Any]:
    entry = doc.get(key) or {}
    if not isinstance(entry, dict):
        raise ParamsFileError(f"{path}: section '{key}' is not a mapping")
    params = entry.get("ros__parameters", {}) or {}
    if not isinstance(params, dict):
        raise ParamsFileError(f"{path}: '{key}.ros__parameters' is not a mapping")
    return dict(params)


def load_node_params(node_name: str, path: str | Path | None = None, include_shared: bool = True) -> dict[str, Any]:
    """Return the parameters node ``node_name`` gets from a ROS 2 parameters file.

    :param node_name: bare node name, e.g. ``"kbcrane_control_node"``; a section keyed
        ``/**/<name>`` or ``/<ns>/<name>`` also matches.
    :param path: the file; the default crane's installed file when None
        (:func:`kbcrane_base.share.default_crane_file`).
    :param include_shared: merge the ``/**`` section in (what the node sees at start); False
        gives the node's own sections only (what ``kbcrane param set --file`` sends).
    :raises ParamsFileError: naming the file and the problem.
    """
    file = Path(path) if path is not None else default_crane_file()
    try:
        doc = yaml.safe_load(file.read_text())
    except OSError as exc:
        raise ParamsFileError(f"cannot read parameters file {file}: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        raise ParamsFileError(f"parameters file {file} is not valid YAML: {exc}") from exc
    if not isinstance(doc, dict):
        raise ParamsFileError(f"parameters file {file} is not a mapping of node sections")
    params = _section(doc, "/**", file) if include_shared else {}
    for key in doc:
        if key == node_name or (isinstance(key, str) and key.endswith("/" + node_name)):
            params.update(_section(doc, key, file))
    return params


def resolve_override(name: str | Path) -> Path:
    """An override file (``--override FILE``): ``name`` when it exists, else the file of that
    name beside the crane file in kbcrane_bringup's config/ (``beyond_paper.yaml``).

    :raises ParamsFileError: neither exists.
    """
    path = Path(name)
    if path.is_file():
        return path
    from kbcrane_base.share import ShareFileError, config_file

    try:
        return config_file(str(name))
    except ShareFileError as exc:
        raise ParamsFileError(f"override file {name} not found (nor in kbcrane_bringup's config/)") from exc


def load_with_overrides(node_name: str, path: str | Path | None = None,
                        overrides: list[str | Path] | tuple[str | Path, ...] = ()) -> dict[str, Any]:
    """:func:`load_node_params` of ``path``, then of each override file in order (its ``/**``
    and node sections; later values win), as rcl applies ``--params-file`` given repeatedly."""
    params = load_node_params(node_name, path)
    for name in overrides:
        params.update(load_node_params(node_name, resolve_override(name)))
    return params
