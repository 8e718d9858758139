"""Independently tuned DCs (`tac design dcs --k`): the gain sweep and its refusals (Kundur)."""

from __future__ import annotations

import shutil

import pytest

from tac.errors import ConfigError
from tac.grid.case import config_dir


@pytest.fixture(scope="module")
def alone():
    """Kundur's DCs tuned alone with no room for a larger gain (margin 1)."""
    from tac.design.dcs import design_dcs

    return design_dcs("kundur", n_modes=3, margin=1.0, log=lambda *_: None)


def test_scaling_refuses_a_k_past_a_dcs_linear_range_naming_it(alone):
    from tac.design.dcs import scale_design

    d = max(alone.dcs, key=lambda x: abs(x.K) / x.K_cap)
    k = 1.01 * d.K_cap / abs(d.K)
    with pytest.raises(ConfigError, match=rf"{d.dc_id} at k={k:g}: .*linear-range cap"):
        scale_design(alone, [1.0, k], log=lambda *_: None)


def test_scaling_refuses_a_k_where_a_dc_alone_is_unstable(alone):
    """Kundur's dc7 destabilises the plant alone at twice its goal gain (the residue design halves
    it); inside its cap, k = 2 is refused on stability, naming dc7."""
    from tac.design.dcs import scale_design

    d7 = next(d for d in alone.dcs if d.dc_id == "dc7")
    assert 2 * abs(d7.K) <= d7.K_cap
    with pytest.raises(ConfigError, match=r"dc7 at k=2: .*unstable eigenvalue.*stability bound"):
        scale_design(alone, [2.0], log=lambda *_: None)


def test_a_margin_makes_room_and_every_k_up_to_it_passes():
    from tac.design.dcs import design_dcs, scale_design

    res = design_dcs("kundur", n_modes=3, margin=2.0, log=lambda *_: None)
    assert all(2 * abs(d.K) <= d.K_cap * (1 + 1e-6) for d in res.dcs)
    k1, k2 = scale_design(res, [1.0, 2.0], log=lambda *_: None)
    assert (k1.design, k2.design) == ("residue-k1", "residue-k2")
    for a, b in zip(k1.dcs, k2.dcs, strict=True):
        assert b.K == pytest.approx(2 * a.K, rel=1e-4)
        assert b.zeta_closed > a.zeta_closed  # a stronger owner damps its own mode more
    assert {"no DC", "fixed set", "all DCs"} <= set(k2.interaction)


def test_the_command_refuses_with_the_dc_and_bound_and_writes_nothing(tmp_path, monkeypatch,
                                                                      capsys):
    from tac.cli import main

    cfg = tmp_path / "config"
    shutil.copytree(config_dir() / "cases", cfg / "cases")
    monkeypatch.setenv("TAC_CONFIG_DIR", str(cfg))
    out = tmp_path / "rep"
    rc = main(["design", "dcs", "--case", "kundur", "--modes", "3", "--k", "1,40",
               "--margin", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and "Traceback" not in err
    assert "at k=40" in err and "linear-range cap" in err and "dc6" in err
    assert not out.exists()
    assert not list((cfg / "cases" / "dc_designs").glob("kundur/independent*"))
    assert main(["design", "dcs", "--case", "kundur", "--k", "1,-2"]) == 1
    assert "positive" in capsys.readouterr().err
