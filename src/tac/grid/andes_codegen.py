"""ANDES in one place: the ``IBRDC`` model registered, its generated code ready, every load the same.

ANDES turns its symbolic models into Python code once ("codegen") and reads it on every load.
By default it keeps that code in ``~/.andes/pycode`` and generates it lazily inside the first
process that loads a case; with our custom ``IBRDC`` model that first process ended up with an
inconsistent model (``KeyError: 'fxc'``), and two first users at once both failed.

Here the code lives next to the interpreter that runs it (``<venv>/share/tac/andes-pycode``, or
``$TAC_ANDES_PYCODE``): it belongs to that venv's ANDES and sympy and to this checkout's IBRDC,
so two clones or venvs never overwrite each other's code and a new HOME (CI, a container, another
user) finds it ready. :func:`ensure_code` makes it once, under an inter-process file lock, in a
*separate* process that writes to a temporary folder renamed into place: readers never see half a
folder, concurrent first users wait on the lock, and no process ever imports stale code.
``scripts/setup.sh`` runs ``python -m tac.grid.andes_codegen`` so that set-up does it up front.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import logging
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

log = logging.getLogger(__name__)
ENV_VAR = "TAC_ANDES_PYCODE"
_STAMP = "tac-stamp.txt"
_ready: Path | None = None


def code_dir() -> Path:
    """Where the generated code lives: ``$TAC_ANDES_PYCODE``, else venv-local, else user cache."""
    if os.environ.get(ENV_VAR):
        return Path(os.environ[ENV_VAR]).expanduser().resolve()
    venv_local = Path(sys.prefix) / "share" / "tac" / "andes-pycode"
    parent = venv_local.parent
    while not parent.exists():
        parent = parent.parent
    if os.access(parent, os.W_OK):
        return venv_local
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return cache / "tac" / f"andes-pycode-{Path(sys.prefix).name}"


def code_key() -> str:
    """What the generated code depends on: ANDES and sympy versions and the IBRDC source."""
    import andes
    import sympy

    src = (Path(__file__).parent / "andes_dc.py").read_bytes()
    dc = hashlib.sha256(src).hexdigest()[:16]
    return f"andes={andes.__version__} sympy={sympy.__version__} ibrdc={dc}"


def _is_current(d: Path, key: str) -> bool:
    stamp = d / _STAMP
    return (d / "__init__.py").is_file() and stamp.is_file() and stamp.read_text().strip() == key


@contextlib.contextmanager
def _locked(path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def ensure_code() -> Path:
    """Register ``IBRDC`` and make sure generated code for every model is current; its folder."""
    global _ready
    from tac.grid.andes_dc import register

    register()
    d = code_dir()
    if _ready == d:
        return d
    key = code_key()
    if not _is_current(d, key):
        with _locked(d.with_name(d.name + ".lock")):
            if not _is_current(d, key):  # another process may have made it while we waited
                _generate(d, key)
    _ready = d
    return d


def _generate(d: Path, key: str) -> None:
    tmp = d.with_name(f"{d.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    t0 = time.monotonic()
    log.warning("generating ANDES code for every model (once per venv) in %s", d)
    proc = subprocess.run(
        [sys.executable, "-m", "tac.grid.andes_codegen", "--generate-into", str(tmp)],
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0 or not (tmp / "__init__.py").is_file():
        shutil.rmtree(tmp, ignore_errors=True)
        tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-20:])
        raise RuntimeError(f"ANDES code generation into {d} failed (rc {proc.returncode}):\n{tail}")
    (tmp / _STAMP).write_text(key + "\n")
    old = d.with_name(f"{d.name}.old-{os.getpid()}")
    if d.exists():
        d.rename(old)
    tmp.rename(d)
    shutil.rmtree(old, ignore_errors=True)
    log.warning("ANDES code ready in %.0f s", time.monotonic() - t0)


def _generate_into(path: Path) -> None:
    """Child process: full code generation for the stock models and IBRDC into ``path``."""
    import andes

    from tac.grid.andes_dc import register

    register()
    andes.config_logger(30)
    path.mkdir(parents=True, exist_ok=True)
    ss = andes.System(options={"pycode_path": str(path)}, no_undill=True, default_config=True)
    ss.prepare(quick=True, incremental=False)
    if "IBRDC" not in (path / "__init__.py").read_text():
        raise SystemExit("IBRDC missing from the generated code")


def load(path: str | Path, **kwargs):
    """``andes.load`` with the project's generated code (made first if needed); quiet logging."""
    import andes

    d = ensure_code()
    andes.config_logger(40)
    logging.getLogger("andes").setLevel(logging.ERROR)
    kwargs.setdefault("no_output", True)
    kwargs.setdefault("default_config", True)
    return andes.load(str(path), pycode_path=str(d), **kwargs)


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m tac.grid.andes_codegen", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--generate-into", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.generate_into:
        _generate_into(args.generate_into)
        return 0
    logging.basicConfig(level=logging.INFO, format="[andes-codegen] %(message)s")
    d = ensure_code()
    print(f"[setup] ANDES code current in {d} ({code_key()})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
