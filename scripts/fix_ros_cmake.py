"""Rewrite the build-machine paths baked into the ROS Jazzy wheels' CMake exports.

The PyPI wheels export ``*__rosidl_generator_py`` targets whose include directories point at
``/opt/python/cp311-cp311/...`` (the wheel builder's Python). Building a message package against
them fails until those paths name this venv's Python headers and numpy. Idempotent: run it after
every (re)install of the wheels.
"""

from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

import numpy

PY_INCLUDE = re.compile(r"/opt/python/cp311-cp311/include/python3\.11")
NP_INCLUDE = re.compile(r"/opt/python/cp311-cp311/lib/python3\.11/site-packages/numpy/_core/include")


def main() -> int:
    prefix = Path(sys.prefix)
    py_inc = sysconfig.get_paths()["include"]
    np_inc = numpy.get_include()
    changed = 0
    for path in prefix.glob("share/*/cmake/*.cmake"):
        text = path.read_text()
        if "/opt/python/" not in text:
            continue
        new = NP_INCLUDE.sub(np_inc, PY_INCLUDE.sub(py_inc, text))
        if new != text:
            path.write_text(new)
            changed += 1
    left = [p for p in prefix.glob("share/*/cmake/*.cmake") if "/opt/python/" in p.read_text()]
    if left:
        print(f"fix_ros_cmake: unknown /opt/python paths remain in {left[0]}", file=sys.stderr)
        return 1
    print(f"fix_ros_cmake: {changed} CMake export file(s) rewritten to {py_inc} and {np_inc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
