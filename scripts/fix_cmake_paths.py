"""Rewrite the wheel build host's include dirs in the ROS wheels' exported CMake files.

The PyPI ROS 2 wheels were built on a manylinux host; about 20 exported ``*.cmake`` files under
``$VENV/share`` name that host's Python and numpy include directories, and CMake refuses to
configure ("includes non-existent path"). This points them at the running interpreter's.
"""

from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

import numpy


def main(venv: str) -> int:
    py_inc = sysconfig.get_paths()["include"]
    np_inc = numpy.get_include()
    share = Path(venv) / "share"
    # /opt/python/cp311-cp311/include/python3.11 and .../site-packages/numpy/(_)core/include
    py_pat = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
    np_pat = re.compile(r"/[^;\"\s]*?/site-packages/numpy/(?:_?core/)?include")
    changed = 0
    for path in share.rglob("*.cmake"):
        text = path.read_text(errors="surrogateescape")
        new = np_pat.sub(np_inc, py_pat.sub(py_inc, text))
        if new != text:
            path.write_text(new, errors="surrogateescape")
            changed += 1
    print(f"[setup] fixed include paths in {changed} CMake files", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
