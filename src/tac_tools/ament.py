"""Resolve packages and executables through the ament index, exactly as ``ros2 run`` does."""

from __future__ import annotations

import os
from pathlib import Path

from tac.errors import ConfigError


def _index():
    from ament_index_python.packages import (
        PackageNotFoundError,
        get_package_prefix,
        get_packages_with_prefixes,
    )

    return PackageNotFoundError, get_package_prefix, get_packages_with_prefixes


def executables(package: str) -> list[Path]:
    """Executables of `package`: files in ``<prefix>/lib/<package>/`` with the exec bit."""
    not_found, get_prefix, _ = _index()
    try:
        prefix = Path(get_prefix(package))
    except not_found as exc:
        raise ConfigError(f"package {package!r} not found in the ament index "
                          f"(AMENT_PREFIX_PATH={os.environ.get('AMENT_PREFIX_PATH', '')!r}); "
                          "did you run `make setup` and `source env.sh`?") from exc
    libdir = prefix / "lib" / package
    if not libdir.is_dir():
        return []
    return sorted(p for p in libdir.iterdir() if p.is_file() and os.access(p, os.X_OK))


def resolve_executable(package: str, executable: str) -> Path:
    found = [p for p in executables(package) if p.name == executable]
    if not found:
        names = ", ".join(p.name for p in executables(package)) or "none"
        raise ConfigError(f"no executable {executable!r} in package {package!r} (has: {names})")
    return found[0]


def packages(prefix_filter: str = "tac_") -> dict[str, list[str]]:
    """Packages (name starting with `prefix_filter`) and their executables."""
    _, _, with_prefixes = _index()
    return {
        name: [p.name for p in executables(name)]
        for name in sorted(with_prefixes())
        if name.startswith(prefix_filter)
    }
