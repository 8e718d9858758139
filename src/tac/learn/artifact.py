"""A trained TA approximator with everything needed to use it: `TAModel`, `save_model`, `load_model`.

On disk a model is a folder::

    <dir>/model.json    structure, scalers, feature names, DC ids, case id + hash, training
                        config, split, metrics, versions (human-readable)
    <dir>/weights.pt    the network's state_dict (tensors only; loaded with weights_only=True)

Loading needs only this package and torch (no pickle of training objects, CPU by default).
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tac.combos import all_combos
from tac.errors import ArtifactError
from tac.grid.features import FEATURES, LEGACY_FEATURES, check_features

from .data import DELAY_FEATURE, measured_names
from .models import TANet, build_net
from .scaling import Scaler, TargetScaler

FORMAT = "tac-ta-model"
FORMAT_VERSION = 1


@dataclass
class TAModel:
    """S_hat(y0, gamma) = exp(sigma * net(scale(y0), gamma) + mu)."""

    net: TANet
    scaler: Scaler
    target: TargetScaler
    case_id: str
    case_hash: str
    dc_ids: list[str]
    feature_names: list[str]
    info: dict[str, Any] = field(default_factory=dict)  # config, split, metrics, history, versions
    model_id: str = ""
    features: str = FEATURES.tag  # the y0 definition of its training data (tac.grid.features)

    @property
    def n_c(self) -> int:
        return len(self.dc_ids)

    @property
    def n_features(self) -> int:
        return len(self.feature_names)

    @property
    def delay_aware(self) -> bool:
        """Whether the model takes the switching delay tau (s) as its last input."""
        return bool(self.feature_names) and self.feature_names[-1] == DELAY_FEATURE

    @property
    def y0_names(self) -> list[str]:
        """The measured features (the inputs but the delay)."""
        return measured_names(self.feature_names)

    @property
    def switch_delays(self) -> list[float]:
        """The switching delays (t_a - t_clear, s) of its training data ([] if not recorded)."""
        return [float(v) for v in self.info.get("switch_delays", [])]

    def device(self) -> torch.device:
        return next(self.net.parameters()).device

    def predict_t(self, y0: np.ndarray, combos: np.ndarray | None = None) -> np.ndarray:
        """Standardised log TA [B, K] for raw y0 [B, F] (or [F]) and combos [K, n_c]."""
        y0 = np.atleast_2d(np.asarray(y0, float))
        combos = all_combos(self.n_c) if combos is None else np.asarray(combos)
        dev = self.device()
        x = torch.as_tensor(self.scaler.transform(y0), dtype=torch.float32, device=dev)
        c = torch.as_tensor(combos, dtype=torch.float32, device=dev)
        self.net.eval()
        with torch.inference_mode():
            e = self.net.combo(c)
            out = [self.net.score(self.net.state(x[i : i + 256]), e) for i in range(0, len(x), 256)]
        return torch.cat(out).cpu().numpy().astype(float)

    def predict_S(self, y0: np.ndarray, combos: np.ndarray | None = None) -> np.ndarray:
        """Estimated Total Action [B, K]."""
        return self.target.to_S(self.predict_t(y0, combos))

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "model_id": self.model_id,
            "case_id": self.case_id,
            "case_hash": self.case_hash,
            "dc_ids": list(self.dc_ids),
            "feature_names": list(self.feature_names),
            "features": self.features,
            "structure": self.net.structure(),
            "scaler": self.scaler.to_dict(),
            "target": self.target.to_dict(),
            "info": self.info,
        }


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_model(model: TAModel, path: str | Path) -> Path:
    """Write the model folder (created if needed); returns the folder."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in model.net.state_dict().items()}
    fd, tmp = tempfile.mkstemp(dir=path, prefix=".weights.", suffix=".tmp")
    os.close(fd)
    try:
        torch.save(state, tmp)
        os.replace(tmp, path / "weights.pt")
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _atomic_write_bytes(path / "model.json", json.dumps(model.to_json(), indent=1).encode())
    return path


def load_model(
    path: str | Path,
    case_hash: str | None = None,
    dc_ids: list[str] | None = None,
    n_features: int | None = None,
    feature_names: list[str] | None = None,
    device: str = "cpu",
    features: str | None = FEATURES.tag,
) -> TAModel:
    """Load a model folder (or its model.json); refuse it if it does not match what is given.

    case_hash, dc_ids (order matters), n_features and feature_names (the measured features:
    a delay-aware model's delay input is not one of them) are checked when given; ``features``:
    the y0 definition the caller forms (this build's by default; None: any).
    """
    path = Path(path)
    folder = path.parent if path.name == "model.json" else path
    mj, wp = folder / "model.json", folder / "weights.pt"
    if not mj.is_file() or not wp.is_file():
        raise ArtifactError(f"{folder}: not a TAC model (needs model.json and weights.pt)")
    try:
        d = json.loads(mj.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ArtifactError(f"{mj}: unreadable model metadata: {exc}") from exc
    if d.get("format") != FORMAT:
        raise ArtifactError(f"{mj}: format {d.get('format')!r} is not {FORMAT!r}")
    if d.get("format_version") != FORMAT_VERSION:
        raise ArtifactError(
            f"{mj}: format_version {d.get('format_version')}, this TAC reads {FORMAT_VERSION}"
        )
    tag = d.get("features", LEGACY_FEATURES)
    if features is not None:
        check_features(tag, f"model {folder}", features)
    if case_hash is not None and d["case_hash"] != case_hash:
        raise ArtifactError(
            f"{mj}: model was trained for case {d['case_id']!r} hash {d['case_hash']!r}, "
            f"but the running case has hash {case_hash!r}; retrain or pick the right model"
        )
    if dc_ids is not None and list(dc_ids) != list(d["dc_ids"]):
        raise ArtifactError(
            f"{mj}: model DC ids {d['dc_ids']} differ from the expected {list(dc_ids)}"
        )
    measured = measured_names(d["feature_names"])
    if n_features is not None and n_features != len(measured):
        raise ArtifactError(
            f"{mj}: model takes {len(measured)} features, caller provides {n_features}"
        )
    if feature_names is not None and list(feature_names) != measured:
        diff = [f"{a}!={b}" for a, b in zip(feature_names, measured, strict=False) if a != b]
        raise ArtifactError(f"{mj}: feature names differ from the model's ({diff[:4] or 'length'})")
    try:
        net = build_net(d["structure"])
        state = torch.load(wp, map_location="cpu", weights_only=True)
        net.load_state_dict(state)
    except (ValueError, RuntimeError, KeyError, TypeError, OSError) as exc:
        raise ArtifactError(f"{folder}: weights do not fit the stored structure: {exc}") from exc
    net.eval().to(device)
    if len(d["scaler"]["mean"]) != len(d["feature_names"]):
        raise ArtifactError(f"{mj}: scaler length differs from the number of features")
    return TAModel(
        net=net,
        scaler=Scaler.from_dict(d["scaler"]),
        target=TargetScaler.from_dict(d["target"]),
        case_id=d["case_id"],
        case_hash=d["case_hash"],
        dc_ids=list(d["dc_ids"]),
        feature_names=list(d["feature_names"]),
        info=d.get("info", {}),
        model_id=d.get("model_id", ""),
        features=tag,
    )
