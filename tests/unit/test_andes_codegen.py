"""ANDES generated code: made once under a lock, safe for concurrent first users, never in HOME."""

import os
import subprocess
import sys
import textwrap

import pytest

from tac.grid import andes_codegen

pytestmark = pytest.mark.andes

BUILD = textwrap.dedent(
    """
    import logging, sys
    logging.basicConfig(level=logging.INFO, stream=sys.stderr)
    from tac.grid.case import load_case
    from tac.grid.factory import make_engine
    e = make_engine("andes", load_case("kundur"))
    e.advance_to(0.1)
    print("built", e.t)
    """
)


def _env(tmp_path):
    env = dict(os.environ)
    env["HOME"] = str(tmp_path / "home")
    env[andes_codegen.ENV_VAR] = str(tmp_path / "pycode")
    (tmp_path / "home").mkdir()
    return env


def test_two_first_users_at_once_on_an_empty_cache_both_succeed(tmp_path):
    env = _env(tmp_path)
    procs = [
        subprocess.Popen([sys.executable, "-c", BUILD], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=600) for p in procs]
    for p, (out, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err[-3000:]
        assert out.startswith("built"), out
    logs = "".join(err for _, err in outs)
    assert logs.count("generating ANDES code") == 1, logs[-3000:]  # the other one waited
    assert (tmp_path / "pycode" / "IBRDC.py").is_file()
    assert not (tmp_path / "home" / ".andes").exists()  # nothing written to the home folder
    assert "Initialization FAILED" not in logs


def test_stale_code_is_regenerated_and_a_current_folder_is_reused(tmp_path, monkeypatch):
    env = _env(tmp_path)
    code = tmp_path / "pycode"
    run = [sys.executable, "-m", "tac.grid.andes_codegen"]
    first = subprocess.run(run, env=env, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    assert "generating ANDES code" in first.stderr
    again = subprocess.run(run, env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and "generating" not in again.stderr, again.stderr
    (code / "tac-stamp.txt").write_text("andes=0.0 sympy=0 ibrdc=old\n")  # e.g. an ANDES upgrade
    (code / "IBRDC.py").unlink()
    stale = subprocess.run(run, env=env, capture_output=True, text=True, timeout=600)
    assert stale.returncode == 0 and "generating ANDES code" in stale.stderr, stale.stderr
    assert (code / "IBRDC.py").is_file()
    assert not list(tmp_path.glob("pycode.tmp-*")) and not list(tmp_path.glob("pycode.old-*"))


def test_code_dir_prefers_the_env_var_then_the_venv(monkeypatch, tmp_path):
    monkeypatch.setenv(andes_codegen.ENV_VAR, str(tmp_path / "x"))
    assert andes_codegen.code_dir() == (tmp_path / "x").resolve()
    monkeypatch.delenv(andes_codegen.ENV_VAR)
    assert andes_codegen.code_dir().is_relative_to(sys.prefix)
