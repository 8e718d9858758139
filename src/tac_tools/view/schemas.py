"""ros2msg schemas for Foxglove: a message's .msg text followed by every type it uses, each
under a ``MSG: pkg/Type`` header (the format rosbag2 writes into MCAP and Foxglove parses).

The texts come from the installed interface files, ``share/<pkg>/msg/<Type>.msg`` in the ament
index (tac_msgs from install/, the standard ones from the venv), so the live view and a bag carry
the same definitions.
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

from tac.errors import ArtifactError

SEPARATOR = "=" * 80
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring", "time", "duration"}
_FIELD = re.compile(r"^\s*([A-Za-z_][\w/]*)(?:<=\d+)?(?:\[[^\]]*\])?\s+([A-Za-z_]\w*)\s*(=)?")


def split_type(type_name: str) -> tuple[str, str]:
    """'tac_msgs/msg/PmuSample' or 'tac_msgs/PmuSample' -> ('tac_msgs', 'PmuSample')."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ArtifactError(f"{type_name!r}: not a message type name (pkg/msg/Type)")


@cache
def msg_text(type_name: str) -> str:
    """The .msg text of a type, from its package's share folder in the ament index."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    pkg, name = split_type(type_name)
    try:
        path = Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg"
    except PackageNotFoundError:
        raise ArtifactError(f"{type_name}: package {pkg!r} is not in the ament index "
                            "(source env.sh; run `make setup`)") from None
    if not path.is_file():
        raise ArtifactError(f"{type_name}: no {path}")
    return path.read_text()


def dependencies(text: str, pkg: str) -> list[str]:
    """The message types a .msg text uses, in order of first use, as 'pkg/Type'."""
    out: list[str] = []
    for line in text.splitlines():
        m = _FIELD.match(line.split("#", 1)[0])
        if not m or m.group(3) or m.group(1) in PRIMITIVES:
            continue  # not a field, a constant, or a primitive
        base = m.group(1)
        full = "std_msgs/Header" if base == "Header" else base if "/" in base else f"{pkg}/{base}"
        full = "/".join(split_type(full))
        if full not in out:
            out.append(full)
    return out


@cache
def ros2msg_schema(type_name: str) -> str:
    """The full ros2msg definition of ``type_name`` (its text, then each dependency once)."""
    pkg, name = split_type(type_name)
    top = msg_text(type_name)
    seen: list[str] = []
    todo = dependencies(top, pkg)
    while todo:
        dep = todo.pop(0)
        if dep in seen or dep == f"{pkg}/{name}":
            continue
        seen.append(dep)
        todo += dependencies(msg_text(dep), split_type(dep)[0])
    parts = [top.rstrip("\n")]
    for dep in seen:
        parts += [SEPARATOR, f"MSG: {dep}", msg_text(dep).rstrip("\n")]
    return "\n".join(parts) + "\n"
