"""Config files: YAML reading and pydantic validation with errors that name the file and key."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from tac.errors import ConfigError

M = TypeVar("M", bound=BaseModel)


def read_yaml(path: str | Path, what: str, key: str | None = None) -> Any:
    """The YAML document in `path` (or its `key` section); ConfigError naming `what` if not."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: cannot read {what}: {exc}") from None
    if key is not None:
        if not isinstance(data, dict) or key not in data:
            raise ConfigError(f"{path}: {key}: missing")
        data = data[key]
    return data


def format_validation_error(exc: ValidationError, source: str = "", prefix: str = "") -> str:
    """One line per problem: ``<source>: <key.path>: <reason>``."""
    lines = []
    for err in exc.errors():
        loc = ""
        for part in ([prefix] if prefix else []) + list(err["loc"]):
            if isinstance(part, int):
                loc += f"[{part}]"
            else:
                loc += ("." if loc else "") + str(part)
        where = f"{source}: " if source else ""
        lines.append(f"{where}{loc or '<root>'}: {err['msg']}")
    return "\n".join(lines)


def parse_config(model: type[M], data: Any, source: str = "", prefix: str = "") -> M:
    """Validate ``data`` into ``model``; a bad value raises ConfigError naming source and key."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source, prefix)) from None


def shown_path(path: str | Path) -> str:
    """``path`` as a committed report shows it: relative to the repository (or the working
    directory) when inside it, so that no report carries the absolute paths of its machine."""
    from tac.grid.case import config_dir

    p = Path(path).resolve()
    for base in (config_dir().resolve().parent, Path.cwd().resolve()):
        if p.is_relative_to(base):
            return str(p.relative_to(base)) or "."
    return str(path)
