"""Total-Action approximators: S_hat(y0, gamma) for a batch of states and a set of combinations.

Every network splits into three parts so that a decision evaluates the y0 part once and the
combination part is pre-computed for all 2^n_c combinations:

    s = net.state(x)       x [B, F] standardised y0            -> per-state tensor
    e = net.combo(c)       c [K, n_c] 0/1 (float)              -> per-combination tensor
    t = net.score(s, e)    -> [B, K] standardised log Total Action

- `MLPNet`: the paper-style baseline, an MLP on [y0, gamma]. Its first layer is linear, so it is
  split exactly into W_x x + W_c gamma (same function, K times fewer first-layer products).
- `StructuredNet`: a y0 encoder h(x) and a combination tower e(gamma) of equal width, joined by a
  bilinear term <h, e> plus linear terms and an optional small head on act(h + e).
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import nn

ACTS = {"relu": nn.ReLU, "silu": nn.SiLU, "tanh": nn.Tanh, "gelu": nn.GELU}


def _act(name: str) -> nn.Module:
    try:
        return ACTS[name]()
    except KeyError as exc:
        raise ValueError(f"unknown activation {name!r}; use one of {sorted(ACTS)}") from exc


def _mlp(sizes: list[int], act: str, last_act: bool = False) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or last_act:
            layers.append(_act(act))
    return nn.Sequential(*layers)


class TANet(nn.Module):
    """Interface shared by the approximators (see module doc)."""

    kind = "base"

    def state(self, x: torch.Tensor) -> torch.Tensor:  # pragma: no cover - interface
        raise NotImplementedError

    def combo(self, c: torch.Tensor) -> torch.Tensor:  # pragma: no cover - interface
        raise NotImplementedError

    def score(self, s: torch.Tensor, e: torch.Tensor) -> torch.Tensor:  # pragma: no cover
        raise NotImplementedError

    def forward(self, x: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        return self.score(self.state(x), self.combo(c))

    def structure(self) -> dict[str, Any]:  # pragma: no cover - interface
        raise NotImplementedError


class MLPNet(TANet):
    """Paper-style MLP on the concatenation [y0, gamma] -> standardised log S."""

    kind = "mlp"

    def __init__(self, n_features: int, n_c: int, hidden: list[int], act: str = "silu") -> None:
        super().__init__()
        if not hidden:
            raise ValueError("MLPNet needs at least one hidden layer")
        self.n_features, self.n_c, self.hidden, self.act_name = n_features, n_c, list(hidden), act
        self.first = nn.Linear(n_features + n_c, hidden[0])
        self.rest = nn.Sequential(_act(act), _mlp(list(hidden) + [1], act))

    def state(self, x):
        w = self.first.weight[:, : self.n_features]
        return x @ w.T + self.first.bias

    def combo(self, c):
        return c @ self.first.weight[:, self.n_features :].T

    def score(self, s, e):
        z = s[:, None, :] + e[None, :, :]  # [B, K, H]
        return self.rest(z).squeeze(-1)

    def structure(self):
        return {
            "kind": self.kind,
            "n_features": self.n_features,
            "n_c": self.n_c,
            "hidden": self.hidden,
            "act": self.act_name,
        }


class StructuredNet(TANet):
    """y0 encoder (once per decision) + combination tower (pre-computed) + bilinear/MLP head."""

    kind = "structured"

    def __init__(
        self,
        n_features: int,
        n_c: int,
        width: int = 64,
        enc_hidden: list[int] | None = None,
        combo_hidden: list[int] | None = None,
        head_hidden: list[int] | None = None,
        act: str = "silu",
    ) -> None:
        super().__init__()
        self.n_features, self.n_c, self.width, self.act_name = n_features, n_c, width, act
        self.enc_hidden = list(enc_hidden if enc_hidden is not None else [128, 128])
        self.combo_hidden = list(combo_hidden if combo_hidden is not None else [64])
        self.head_hidden = list(head_hidden if head_hidden is not None else [])
        self.encoder = _mlp([n_features] + self.enc_hidden + [width], act)
        self.tower = _mlp([n_c] + self.combo_hidden + [width], act)
        self.lin_h = nn.Linear(width, 1)
        self.lin_e = nn.Linear(width, 1, bias=False)
        self.head = (
            nn.Sequential(_act(act), _mlp([width] + self.head_hidden + [1], act))
            if self.head_hidden
            else None
        )
        self._scale = 1.0 / math.sqrt(width)

    def state(self, x):
        h = self.encoder(x)
        return torch.cat([h, self.lin_h(h)], dim=1)  # [B, W+1]

    def combo(self, c):
        e = self.tower(2.0 * c - 1.0)
        return torch.cat([e, self.lin_e(e)], dim=1)  # [K, W+1]

    def score(self, s, e):
        h, bh = s[:, :-1], s[:, -1:]
        ee, be = e[:, :-1], e[:, -1]
        out = (h * self._scale) @ ee.T + bh + be[None, :]
        if self.head is not None:
            out = out + self.head(h[:, None, :] + ee[None, :, :]).squeeze(-1)
        return out

    def structure(self):
        return {
            "kind": self.kind,
            "n_features": self.n_features,
            "n_c": self.n_c,
            "width": self.width,
            "enc_hidden": self.enc_hidden,
            "combo_hidden": self.combo_hidden,
            "head_hidden": self.head_hidden,
            "act": self.act_name,
        }


class EnsembleNet(TANet):
    """Mean of the standardised log-TA predictions of several members (e.g. seeds)."""

    kind = "ensemble"

    def __init__(self, members: list[TANet]) -> None:
        super().__init__()
        if not members:
            raise ValueError("an ensemble needs at least one member")
        self.members = nn.ModuleList(members)

    def state(self, x):
        return tuple(m.state(x) for m in self.members)

    def combo(self, c):
        return tuple(m.combo(c) for m in self.members)

    def score(self, s, e):
        out = self.members[0].score(s[0], e[0])
        for m, si, ei in zip(self.members[1:], s[1:], e[1:], strict=True):
            out = out + m.score(si, ei)
        return out / len(self.members)

    def structure(self):
        return {"kind": self.kind, "members": [m.structure() for m in self.members]}


def build_net(structure: dict[str, Any]) -> TANet:
    """Rebuild a network from its `structure()` dict (used by the artifact loader)."""
    s = dict(structure)
    kind = s.pop("kind", None)
    if kind == "mlp":
        return MLPNet(**s)
    if kind == "structured":
        return StructuredNet(**s)
    if kind == "ensemble":
        return EnsembleNet([build_net(m) for m in s["members"]])
    raise ValueError(f"unknown model kind {kind!r} (known: mlp, structured, ensemble)")
