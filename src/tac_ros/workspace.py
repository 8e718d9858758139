"""Where the TAC workspace lives and the environment its ROS processes need.

Mirrors what ``source install/setup.bash`` does for a merged colcon install on top of the Jazzy
wheels in the venv, so ``tac run`` works whether or not ``env.sh`` was sourced.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

PY = f"python{sys.version_info.major}.{sys.version_info.minor}"


def repo_root() -> Path:
    """The checkout this `tac` was installed from (editable install), or $TAC_ROOT."""
    if os.environ.get("TAC_ROOT"):
        return Path(os.environ["TAC_ROOT"]).resolve()
    return Path(__file__).resolve().parents[2]


def install_prefix() -> Path:
    return repo_root() / "install"


def _prepend(env: dict[str, str], key: str, *paths: Path | str) -> None:
    parts = [str(p) for p in paths]
    old = [p for p in env.get(key, "").split(os.pathsep) if p and p not in parts]
    env[key] = os.pathsep.join(parts + old)


def ros_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for a ROS process of this workspace (loopback-only DDS unless set otherwise)."""
    env = dict(os.environ if base is None else base)
    venv, inst = Path(sys.prefix), install_prefix()
    _prepend(env, "AMENT_PREFIX_PATH", inst, venv)
    _prepend(env, "CMAKE_PREFIX_PATH", inst, venv)
    _prepend(env, "LD_LIBRARY_PATH", inst / "lib", venv / "lib")
    _prepend(env, "PYTHONPATH", inst / "lib" / PY / "site-packages")
    _prepend(env, "PATH", venv / "bin")
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env
