"""Building blocks of the batched device equations: parameters as column tensors, the ANDES
transfer-function blocks (lag, lead-lag, anti-windup) and complex numbers as (re, im) pairs.

Every signal is a real ``[n_dev, B]`` tensor (devices x samples). Complex quantities (phasors,
impedances) are carried as two real tensors, so that the whole right-hand side is real
arithmetic: one graph that ``torch.compile`` fuses into a few loops (it does not generate code
for complex dtypes) and that TorchScript traces as well.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch


class Params:
    """Attribute access to one model's parameters as column tensors ``[n, 1]``."""

    def __init__(self, vals: dict, t):
        for k, v in vals.items():
            setattr(self, k, t(np.asarray(v, float)[:, None]))


class Cx(NamedTuple):
    """A complex tensor as its real and imaginary parts."""

    re: torch.Tensor
    im: torch.Tensor

    def __getitem__(self, i):  # rows (devices / buses), like a tensor
        return Cx(self.re[i], self.im[i])

    def __add__(self, o):
        return Cx(self.re + o.re, self.im + o.im)

    def __sub__(self, o):
        return Cx(self.re - o.re, self.im - o.im)

    def __mul__(self, o):
        if isinstance(o, Cx):
            return Cx(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)
        return Cx(self.re * o, self.im * o)

    def abs(self):
        return torch.sqrt(self.re * self.re + self.im * self.im)

    def angle(self):
        return torch.atan2(self.im, self.re)

    def conj(self):
        return Cx(self.re, -self.im)

    def complex(self):
        return torch.complex(self.re, self.im)

    @staticmethod
    def of(z: torch.Tensor) -> Cx:
        return Cx(z.real.contiguous(), z.imag.contiguous())


def cmatmul(Zs: torch.Tensor, v: Cx) -> Cx:
    """``Z @ v`` with ``Zs = [[Zr, -Zi], [Zi, Zr]]`` (see :func:`stacked`): one real matmul."""
    out = Zs @ torch.cat([v.re, v.im], 0)
    n = out.shape[0] // 2
    return Cx(out[:n], out[n:])


def stacked(Z: np.ndarray) -> np.ndarray:
    """The real ``[2m, 2n]`` form of a complex ``[m, n]`` matrix, for :func:`cmatmul`."""
    return np.block([[Z.real, -Z.imag], [Z.imag, Z.real]])


def clip(x, lo, hi):
    return torch.minimum(torch.maximum(x, lo), hi)


class Lag:
    """``T y' = K u - y``; ``T = 0``: ``y = K u``."""

    def __init__(self, T, t):
        T = np.asarray(T, float)[:, None]
        self.pos = t((T > 0).astype(float))
        self.neg = t((T <= 0).astype(float))
        self.kind = "lag" if np.all(T > 0) else "static" if np.all(T <= 0) else "mixed"
        self.inv = t(np.where(T > 0, 1.0 / np.where(T > 0, T, 1.0), 0.0))

    def __call__(self, x, ku):
        # all-lag / all-static blocks skip the blend (same values, fewer tiny ops at B = 1)
        if self.kind == "lag":
            y = x
        elif self.kind == "static":
            y = ku
        else:
            y = self.pos * x + self.neg * ku
        return y, (ku - x) * self.inv


class LeadLag:
    """``K (1 + s Tn) / (1 + s Td)``; ``Td = 0``: ``y = K u``."""

    def __init__(self, Tn, Td, t):
        Tn, Td = np.asarray(Tn, float)[:, None], np.asarray(Td, float)[:, None]
        pos = Td > 0
        self.pos = t(pos.astype(float))
        self.neg = t((~pos).astype(float))
        self.kind = "lag" if np.all(pos) else "static" if not np.any(pos) else "mixed"
        self.inv = t(np.where(pos, 1.0 / np.where(pos, Td, 1.0), 0.0))
        self.ratio = t(np.where(pos, Tn / np.where(pos, Td, 1.0), 0.0))

    def __call__(self, x, u, K=None):
        d = u - x
        if self.kind == "lag":
            y = x + self.ratio * d
        elif self.kind == "static":
            y = u
        else:
            y = self.pos * (x + self.ratio * d) + self.neg * u
        return (y if K is None else K * y), d * self.inv


def anti_windup(dx, x, lo, hi):
    """No derivative pushing a state past its limit."""
    dx = torch.where(x >= hi, dx.clamp(max=0.0), dx)
    return torch.where(x <= lo, dx.clamp(min=0.0), dx)
