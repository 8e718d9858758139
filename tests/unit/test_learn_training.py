"""Training, model artifact and the train/evaluate commands (small synthetic data, seconds)."""

import json

import numpy as np
import pytest
import torch

from tac import cli
from tac.errors import ArtifactError
from tac.learn import (
    EventTable,
    TrainConfig,
    evaluate_model,
    fit,
    load_model,
    make_split,
    save_model,
)
from tac.learn.synthetic import SyntheticSystem

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("syn5")
    SyntheticSystem(n_c=5, seed=1).make_dataset(root, n_oc=6)
    return root, EventTable.from_dataset(root)


def test_structured_learns_ranking_on_held_out_oc(data):
    _, table = data
    s = make_split(table, "ocs:OC06")
    cfg = TrainConfig(arch="structured", epochs=80, head_hidden=[32], width=32, enc_hidden=[64, 64])
    model = fit(table.subset(s.train), [cfg], folds=1, progress=False)
    _, summ, _ = evaluate_model(model, table.subset(s.test))
    assert summ["mean_spearman"] > 0.8
    assert summ["median_regret"] < 0.05
    assert model.info["loss_history"][-1] < model.info["loss_history"][0]


def test_mlp_and_seeded_reproducibility(data):
    _, table = data
    cfg = TrainConfig(arch="mlp", hidden=[32, 32], epochs=5)
    a = fit(table, [cfg], folds=1, progress=False)
    b = fit(table, [cfg], folds=1, progress=False)
    assert np.allclose(a.predict_S(table.y0[:3]), b.predict_S(table.y0[:3]))


def test_cv_picks_a_config(data):
    _, table = data
    cfgs = [
        TrainConfig(epochs=3, width=16, enc_hidden=[16]),
        TrainConfig(epochs=3, lr=1e-3, width=16, enc_hidden=[16]),
    ]
    m = fit(table, cfgs, folds=2, progress=False)
    assert len(m.info["cv"]) == 2 and m.info["config"] in [c.model_dump() for c in cfgs]


def test_artifact_roundtrip_and_refusals(data, tmp_path):
    _, table = data
    m = fit(
        table,
        [TrainConfig(epochs=2, width=16, enc_hidden=[16], head_hidden=[8])],
        folds=1,
        progress=False,
    )
    p = save_model(m, tmp_path / "model")
    meta = table.meta
    m2 = load_model(
        p,
        case_hash=meta.case_hash,
        dc_ids=meta.dc_ids,
        n_features=len(meta.feature_names),
        feature_names=meta.feature_names,
    )
    assert np.allclose(m.predict_S(table.y0[:4]), m2.predict_S(table.y0[:4]))
    assert m2.dc_ids == meta.dc_ids and m2.case_id == meta.case_id
    with pytest.raises(ArtifactError, match="hash"):
        load_model(p, case_hash="other")
    with pytest.raises(ArtifactError, match="DC ids"):
        load_model(p, dc_ids=meta.dc_ids[::-1])
    with pytest.raises(ArtifactError, match="features"):
        load_model(p, n_features=3)
    with pytest.raises(ArtifactError, match="not a TAC model"):
        load_model(tmp_path / "nothing")
    d = json.loads((p / "model.json").read_text())
    d["structure"]["width"] = 99
    (p / "model.json").write_text(json.dumps(d))
    with pytest.raises(ArtifactError, match="weights do not fit"):
        load_model(p)


def test_train_and_evaluate_commands(data, tmp_path, capsys):
    root, _ = data
    out = tmp_path / "m"
    rc = cli.main(
        [
            "train",
            "--data",
            str(root),
            "--out",
            str(out),
            "--split",
            "faults:57,85",
            "--epochs",
            "3",
            "--width",
            "16",
            "--enc-hidden",
            "16",
            "--head-hidden",
            "none",
            "8",
            "--folds",
            "2",
            "--quiet",
            "--threads",
            "1",
        ]
    )
    assert rc == 0 and (out / "model.json").is_file()
    info = json.loads((out / "model.json").read_text())["info"]
    assert info["split"] == "faults:57,85" and "test_metrics" in info and len(info["cv"]) == 2
    rep = tmp_path / "rep"
    rc = cli.main(
        [
            "evaluate",
            "--model",
            str(out),
            "--data",
            str(root),
            "--out",
            str(rep),
            "--learning-curve",
            "--oc-counts",
            "1,3",
            "--curve-epochs",
            "2",
            "--quiet",
        ]
    )
    assert rc == 0
    for f in ("README.md", "summary.json", "events.csv", "per_event.png", "learning_curve.png"):
        assert (rep / f).is_file(), f
    s = json.loads((rep / "summary.json").read_text())
    assert s["summary"]["n_events"] == 12 and [c["n_ocs"] for c in s["curve"]] == [1, 3]
    assert "spearman=" in capsys.readouterr().out


def test_ensemble_roundtrip_and_decide(data, tmp_path):
    from tac.coordinate import decide

    _, table = data
    cfg = TrainConfig(epochs=2, width=16, enc_hidden=[16], head_hidden=[8])
    m = fit(table, [cfg], folds=1, progress=False, ensemble=2)
    assert m.net.structure()["kind"] == "ensemble" and len(m.net.members) == 2
    m2 = load_model(save_model(m, tmp_path / "ens"))
    assert np.allclose(m.predict_S(table.y0[:2]), m2.predict_S(table.y0[:2]))
    d = decide(m2, table.y0[0])
    assert d.code == int(np.argmin(m2.predict_S(table.y0[0])[0]))
