"""A numpy float32 twin of a TA network for the coordinator's hot path (one y0, CPU, one thread).

A decision on the shipped 5-member ensemble is ~0.2 MFLOP, but through torch it is ~40 small ops
at several microseconds of dispatch each (~0.5 ms). `FastNet` reads the weights once and runs the
same arithmetic in numpy in ~10 calls, with the members stacked so that the call count does not
grow with them:

- state: members with the same layer shapes form a group; a group's first layer is one
  [F+1, G*H] matvec (all members read the same x; the bias is a row, x ends with a 1), each
  further layer one stacked [G,1,H+1]x[G,H+1,H'] matmul into pre-allocated buffers;
- the combination part is a table E [K, D] of every member's combination embedding (the tower
  output e(gamma) of a StructuredNet, then a 1; gamma W_c^T of an MLPNet), built once with the
  torch nets, the members' column blocks side by side;
- a StructuredNet's bilinear + linear terms are linear in [e, 1]:
  ``t = (h/sqrt(W))·e + w_h·h + b_h + w_e·e = (h/sqrt(W) + w_e)·e + b_hat``; b_hat = w_h·h + b_h
  is one more output of the encoder's last layer (its weights extended by W^T w_h), so the linear
  part of the ensemble for all K combinations is one matvec ``E @ u`` with
  ``u = [(h/sqrt(W) + w_e)/M, b_hat/M]`` per member;
- a StructuredNet's optional head and an MLPNet's layers after the first are non-linear in the
  combination: evaluated on [K, H] per decision (numpy, same layers).

Values equal the torch net's within float32 rounding (the sums run in another order); the
coordinator guards its argmin against that (see `Coordinator.decide`). Another net class, or an
activation without a numpy twin, raises `Unsupported` and the coordinator keeps the torch path.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from itertools import pairwise

import numpy as np
import torch
from scipy.special import erf, expit
from torch import nn

from tac.learn.models import EnsembleNet, MLPNet, StructuredNet

Act = Callable[[np.ndarray, np.ndarray], np.ndarray]


class Unsupported(ValueError):
    """The net has a part without a numpy twin here; use the torch path."""


# -- activations: act(z, out) -> out (out may be z) --------------------------------------------
def _relu(z: np.ndarray, out: np.ndarray) -> np.ndarray:
    return np.maximum(z, 0, out=out)


def _silu(z: np.ndarray, out: np.ndarray) -> np.ndarray:
    return np.multiply(z, expit(z), out=out)  # x * sigmoid(x), as torch.nn.SiLU


def _tanh(z: np.ndarray, out: np.ndarray) -> np.ndarray:
    return np.tanh(z, out=out)


def _gelu(z: np.ndarray, out: np.ndarray) -> np.ndarray:
    g = erf(z * np.float32(1 / math.sqrt(2)))
    g += 1
    g *= 0.5
    return np.multiply(z, g, out=out)


def _gelu_tanh(z: np.ndarray, out: np.ndarray) -> np.ndarray:
    g = np.tanh(np.float32(math.sqrt(2 / math.pi)) * (z + np.float32(0.044715) * z**3))
    g += 1
    g *= 0.5
    return np.multiply(z, g, out=out)


def _act(mod: nn.Module) -> Act:
    t = type(mod)
    if t is nn.ReLU:
        return _relu
    if t is nn.SiLU:
        return _silu
    if t is nn.Tanh:
        return _tanh
    if t is nn.GELU:
        return _gelu if mod.approximate == "none" else _gelu_tanh
    raise Unsupported(f"no numpy twin for {t.__name__}")


def _torch_act_out(fn: Act):
    """torch's own kernel for an activation, writing into an out tensor (a view of a numpy
    buffer): ~1/2 the time of the numpy expression on ~10^3 floats, and the torch net's values
    bit for bit; None where this torch lacks it (then the numpy twin runs)."""
    ops = {
        _silu: lambda x, out: torch._C._nn.silu(x, out=out),
        _relu: lambda x, out: torch.clamp(x, min=0, out=out),
        _tanh: lambda x, out: torch.tanh(x, out=out),
        _gelu: lambda x, out: torch._C._nn.gelu(x, out=out),
        _gelu_tanh: lambda x, out: torch._C._nn.gelu(x, approximate="tanh", out=out),
    }
    f = ops.get(fn)
    if f is None:
        return None
    try:  # probe: the same values as the numpy twin, into a strided out
        z = np.linspace(-6, 6, 24, dtype=np.float32).reshape(2, 1, 12)
        buf = np.zeros((2, 1, 13), np.float32)
        f(torch.from_numpy(z), torch.from_numpy(buf[:, :, :12]))
        if not np.allclose(buf[:, :, :12], fn(z.copy(), z.copy()), rtol=1e-5, atol=1e-6):
            return None
    except Exception:  # noqa: BLE001 - any failure: the numpy twin
        return None
    return f


def _np(t: torch.Tensor) -> np.ndarray:
    return np.ascontiguousarray(t.detach().cpu().double().numpy())


def _ops(mod: nn.Module) -> list[tuple]:
    """A module as a flat list of ("lin", W^T [in, out], b [out]) (float64) / ("act", fn)."""
    if type(mod) is nn.Sequential:
        return [op for m in mod for op in _ops(m)]
    if type(mod) is nn.Linear:
        W = _np(mod.weight)
        b = np.zeros(W.shape[0]) if mod.bias is None else _np(mod.bias)
        return [("lin", W.T.copy(), b)]
    return [("act", _act(mod))]


def _signature(ops: list[tuple]) -> tuple:
    return tuple(("lin", op[1].shape) if op[0] == "lin" else ("act", op[1]) for op in ops)


def _f32(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float32)


_TORCH_ACT: dict = {}


def _act_inplace(fn: Act, z: np.ndarray) -> np.ndarray:
    """fn on a fresh array, in place: torch's kernel where available (scipy's expit is slow)."""
    if fn not in _TORCH_ACT:
        _TORCH_ACT[fn] = _torch_act_out(fn)
    tf = _TORCH_ACT[fn]
    if tf is None or not z.flags.c_contiguous:
        return fn(z, z)
    t = torch.from_numpy(z)
    tf(t, out=t)
    return z


def _run(ops: list[tuple], z: np.ndarray) -> np.ndarray:
    """Apply float32 `ops` to a fresh array z [B, in] (activations work in place)."""
    for op in ops:
        if op[0] == "lin":
            z = z @ op[1]
            z += op[2]
        else:
            z = _act_inplace(op[1], z)
    return z


class _Stack:
    """G layer lists of the same shapes, applied side by side to one shared input.

    `vec(xa)`: xa [F+1] float32 ending with 1 -> [G, out] (a buffer of this stack, or `out`
    [G, 1, out] where given and the last op is linear); `batch(x)`: x [B, F] -> [G, B, out]
    (fresh). The first op must be linear."""

    def __init__(self, op_lists: list[list[tuple]], out: np.ndarray | None = None) -> None:
        if any(ops[0][0] != "lin" for ops in op_lists):
            raise Unsupported("a layer list that does not start with a Linear")
        G = self.G = len(op_lists)
        ref = op_lists[0]
        # batch form (float32): first layer side by side, then stacked [G, in, out]
        first = [ops[0] for ops in op_lists]
        self.h0 = ref[0][1].shape[1]
        W0 = np.concatenate([op[1] for op in first], axis=1)
        b0 = np.concatenate([op[2] for op in first])
        self.W0s = _f32(np.stack([op[1] for op in first]))  # [G, in, h0]
        self.b0s = _f32(np.stack([op[2] for op in first])[:, None, :])
        self.rest: list[tuple] = []
        for j in range(1, len(ref)):
            col = [ops[j] for ops in op_lists]
            if col[0][0] == "lin":
                self.rest.append(
                    (
                        "lin",
                        _f32(np.stack([op[1] for op in col])),
                        _f32(np.stack([op[2] for op in col])[:, None, :]),
                    )
                )
            else:
                self.rest.append(col[0])
        # vec form: biases as the last weight row, inputs in buffers ending with a 1
        self.W0a = _f32(np.concatenate([W0, b0[None]], axis=0))  # [F+1, G*h0]
        self.prog: list[tuple] = []  # ("lin", Wa [G, in+1, out], in_buf, out_buf) / ("act", ...)
        direct = out is not None and (not self.rest or self.rest[-1][0] == "lin")
        if direct and not self.rest:
            cur = out.reshape(1, G * self.h0)
            assert np.shares_memory(cur, out)
        else:
            cur = np.empty((1, G * self.h0), np.float32)  # output of the first layer
        self.z0 = cur
        cur = cur.reshape(G, 1, self.h0)
        for j, op in enumerate(self.rest):
            if op[0] == "lin":
                W, b = op[1], op[2]
                n_in, n_out = W.shape[1], W.shape[2]
                aug = np.ones((G, 1, n_in + 1), np.float32)
                self.prog.append(("copy", cur, aug[:, :, :n_in]))
                last = direct and j == len(self.rest) - 1
                o = out if last else np.empty((G, 1, n_out), np.float32)
                self.prog.append(("lin", np.concatenate([W, b], axis=1), aug, o))
                cur = o
            else:
                self.prog.append(("act", op[1], cur, cur))
        # an activation followed by a Linear writes into the Linear's input buffer directly
        fused: list[tuple] = []
        for p in self.prog:
            if p[0] == "copy" and fused and fused[-1][0] == "act" and fused[-1][3] is p[1]:
                fused[-1] = ("act", fused[-1][1], fused[-1][2], p[2])
            else:
                fused.append(p)
        # activations through torch's kernels on views of the buffers where available
        self.prog = []
        for p in fused:
            f = _torch_act_out(p[1]) if p[0] == "act" else None
            if f is not None:
                p = ("tact", f, torch.from_numpy(p[2]), torch.from_numpy(p[3]))
            self.prog.append(p)
        self.vec_out = cur.reshape(G, -1)
        self.direct = direct

    def vec(self, xa: np.ndarray) -> np.ndarray:
        np.matmul(xa, self.W0a, out=self.z0[0])
        for p in self.prog:
            if p[0] == "lin":
                np.matmul(p[2], p[1], out=p[3])
            elif p[0] == "tact":
                p[1](p[2], out=p[3])
            elif p[0] == "act":
                p[1](p[2], p[3])
            else:
                np.copyto(p[2], p[1])
        return self.vec_out

    def batch(self, x: np.ndarray) -> np.ndarray:
        z = np.matmul(x, self.W0s)  # [G, B, h0]
        z += self.b0s
        for op in self.rest:
            if op[0] == "lin":
                z = np.matmul(z, op[1])
                z += op[2]
            else:
                z = _act_inplace(op[1], z)
        return z


class _Member:
    """One net of the ensemble, read for the numpy path (weights in float64 until stacked)."""

    def __init__(self, m: nn.Module, inv_m: float) -> None:
        t = type(m)
        self.torch = m
        if t is StructuredNet:
            self.kind = "structured"
            ops = _ops(m.encoder)
            if ops[-1][0] != "lin":
                raise Unsupported("an encoder that does not end with a Linear")
            w_h, b_h = _np(m.lin_h.weight)[0], float(_np(m.lin_h.bias)[0])
            W, b = ops[-1][1], ops[-1][2]  # the last layer, extended by b_hat = w_h.h + b_h
            ops[-1] = (
                "lin",
                np.concatenate([W, (W @ w_h)[:, None]], 1),
                np.append(b, b @ w_h + b_h),
            )
            self.state_ops = ops
            self.tower_ops = _ops(m.tower)
            self.tower_in = "pm1"  # the tower reads 2c - 1
            self.nw = m.width
            self.bw = m.width + 1  # the block [e, 1]
            self.a64 = np.append(np.full(m.width, m._scale), 1.0) * inv_m
            self.c64 = np.append(_np(m.lin_e.weight)[0], 0.0) * inv_m
            self.a, self.c = _f32(self.a64), _f32(self.c64)
            self.nl_ops = [_cast(op) for op in _ops(m.head)] if m.head is not None else None
        elif t is MLPNet:
            self.kind = "mlp"
            w = _np(m.first.weight)
            self.state_ops = [("lin", w[:, : m.n_features].T.copy(), _np(m.first.bias))]
            self.tower_ops = [("lin", w[:, m.n_features :].T.copy(), np.zeros(w.shape[0]))]
            self.tower_in = "01"
            self.nw = self.bw = m.hidden[0]
            self.nl_ops = [_cast(op) for op in _ops(m.rest)]
        else:
            raise Unsupported(f"no numpy path for {t.__name__}")


def _cast(op: tuple) -> tuple:
    return ("lin", _f32(op[1]), _f32(op[2])) if op[0] == "lin" else op


def _groups(members: list[_Member], key) -> list[list[int]]:
    """Member indices grouped by key (first-seen order)."""
    out: dict = {}
    for i, m in enumerate(members):
        out.setdefault(key(m), []).append(i)
    return list(out.values())


class FastNet:
    """numpy evaluation of `net` (MLPNet, StructuredNet or an EnsembleNet of them), see module."""

    def __init__(self, net: nn.Module, n_c: int) -> None:
        if type(net) not in (EnsembleNet, StructuredNet, MLPNet):
            raise Unsupported(f"no numpy path for {type(net).__name__}")
        nets = list(net.members) if type(net) is EnsembleNet else [net]
        self.n_c = n_c
        self.M = len(nets)
        inv_m = 1.0 / len(nets)
        ms = self.members = [_Member(m, inv_m) for m in nets]
        self.inv_m = np.float32(inv_m) if len(nets) > 1 else None
        # state groups; the table's column blocks in state-group order (one span per group)
        self.state_groups = _groups(ms, lambda m: (m.kind, _signature(m.state_ops)))
        self.cols: list[slice] = [slice(0, 0)] * len(ms)
        off = 0
        for g in self.state_groups:
            for i in g:
                self.cols[i] = slice(off, off + ms[i].bw)
                off += ms[i].bw
        self.D = off
        self._u = np.zeros(self.D, np.float32)
        # per state group of StructuredNets: u = [h, b_hat] * a + c; without heads (h is not
        # needed by itself) a and c are folded into the last encoder layer, which then writes u
        self._lin: list[tuple | str | None] = []
        self._state_stacks = []
        for g in self.state_groups:
            ops = [ms[i].state_ops for i in g]
            if ms[g[0]].kind != "structured":
                self._lin.append(None)
                self._state_stacks.append(_Stack(ops))
                continue
            u = self._u[self.cols[g[0]].start : self.cols[g[-1]].stop].reshape(len(g), -1)
            if all(ms[i].nl_ops is None for i in g):
                folded = []
                for i, o in zip(g, ops, strict=True):
                    a, c = ms[i].a64, ms[i].c64
                    W, b = o[-1][1], o[-1][2]
                    folded.append(o[:-1] + [("lin", W * a[None, :], b * a + c)])
                st = _Stack(folded, out=u.reshape(len(g), 1, -1))
                if st.direct:
                    self._lin.append("direct")
                    self._state_stacks.append(st)
                    continue
            self._lin.append((np.stack([ms[i].a for i in g]), np.stack([ms[i].c for i in g]), u))
            self._state_stacks.append(_Stack(ops))
        self.tower_groups = _groups(ms, lambda m: (m.tower_in, _signature(m.tower_ops)))
        self._tower_stacks = [_Stack([ms[i].tower_ops for i in g]) for g in self.tower_groups]
        self._tower_spans = [  # a tower group's u blocks, where side by side in its order
            slice(self.cols[g[0]].start, self.cols[g[-1]].stop)
            if all(self.cols[a].stop == self.cols[b].start for a, b in pairwise(g))
            else None
            for g in self.tower_groups
        ]
        self.has_lin = any(v is not None for v in self._lin)
        self._xa = np.ones(self._state_stacks[0].W0a.shape[0], np.float32)

    # -- the combination part ------------------------------------------------------------------
    def table(self, codes: np.ndarray, chunk: int = 1 << 16) -> np.ndarray:
        """E [len(codes), D] for the combinations with these codes, with the torch nets (the
        same embeddings as the torch path's pre-computed combinations)."""
        codes = np.asarray(codes, np.int64)
        E = np.empty((len(codes), self.D), np.float32)
        bits = np.arange(self.n_c, dtype=np.int64)
        with torch.inference_mode():
            for s in range(0, len(codes), chunk):
                k = codes[s : s + chunk]
                c = torch.as_tensor(((k[:, None] >> bits) & 1).astype(np.float32))
                for i, m in enumerate(self.members):
                    e = m.torch.combo(c)
                    cs = self.cols[i]
                    if m.kind == "structured":
                        E[s : s + len(k), cs.start : cs.stop - 1] = e[:, :-1].cpu().numpy()
                        E[s : s + len(k), cs.stop - 1] = 1.0
                    else:
                        E[s : s + len(k), cs] = e.cpu().numpy()
        return E

    def score_combos(self, st: tuple, c: np.ndarray) -> np.ndarray:
        """`score` for 0/1 combinations c [B, n_c] through the numpy towers (no table)."""
        u, nls = st
        c = np.asarray(c, np.float32)
        t = np.zeros(c.shape[0], np.float32)
        nl_s = dict(nls)
        for g, st_, span in zip(
            self.tower_groups, self._tower_stacks, self._tower_spans, strict=True
        ):
            m0 = self.members[g[0]]
            z = st_.batch(2.0 * c - 1.0 if m0.tower_in == "pm1" else c)  # [G, B, nw]
            if m0.kind == "structured" and u is not None:
                if span is not None:
                    U = u[span].reshape(len(g), -1)
                    t += np.matmul(z, U[:, : m0.nw, None]).sum(0)[:, 0]
                    t += U[:, m0.nw].sum()
                else:
                    for j, i in enumerate(g):
                        ui = u[self.cols[i]]
                        t += z[j] @ ui[: m0.nw] + ui[m0.nw]
            for j, i in enumerate(g):
                m = self.members[i]
                if m.nl_ops is not None:
                    y = _run(m.nl_ops, z[j] + nl_s[i])[:, 0]
                    if self.inv_m is not None:
                        y *= self.inv_m
                    t += y
        return t

    # -- per decision ----------------------------------------------------------------------------
    def state_of(self, x: np.ndarray) -> tuple:
        """`state` for a standardised x [F]."""
        self._xa[:-1] = x
        return self.state(self._xa)

    def state(self, xa: np.ndarray) -> tuple:
        """For [x, 1] (x standardised, float32 [F+1]): (u [D] | None, [(member, s)] for the
        non-linear parts); buffers of this FastNet, valid until the next call."""
        nls = []
        for g, st, lin in zip(self.state_groups, self._state_stacks, self._lin, strict=True):
            z = st.vec(xa)  # [G, bw]
            if lin == "direct":
                continue  # wrote u (no non-linear parts in this group)
            if lin is not None:
                a, c, u = lin
                np.multiply(z, a, out=u)
                u += c
            for j, i in enumerate(g):
                if self.members[i].nl_ops is not None:
                    nls.append((i, z[j, : self.members[i].nw]))
        return (self._u if self.has_lin else None), nls

    @staticmethod
    def copy_state(st: tuple) -> tuple:
        u, nls = st
        return (None if u is None else u.copy()), [(i, s.copy()) for i, s in nls]

    def score(self, st: tuple, E: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Standardised log TA [B] float32 for embedding rows E [B, D] and a `state`."""
        u, nls = st
        if u is not None:
            t = np.matmul(E, u, out=out)
        else:
            t = np.zeros(E.shape[0], np.float32) if out is None else out
            t.fill(0)
        for i, s in nls:
            m = self.members[i]
            cs = self.cols[i]
            y = _run(m.nl_ops, E[:, cs.start : cs.start + m.nw] + s)[:, 0]
            if self.inv_m is not None:
                y *= self.inv_m
            t += y
        return t
