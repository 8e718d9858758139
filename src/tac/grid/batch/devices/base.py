"""What a device family declares (the way ANDES declares a model: states, parameters and
equations together) and the per-evaluation context the families read and write."""

from __future__ import annotations

from typing import ClassVar


class Family:
    """One ANDES device model (or a few sharing their equations) of the batch engine.

    ``model``: the ANDES model name; ``states``: its integrated state variables (initial values
    come from ANDES); ``limits``: ``{state: (lower parameter, upper parameter)}`` anti-windup
    limits, clamped after each step. ``__init__`` reads the parameters (``m.p[model]``) and
    builds the blocks; :meth:`equations` writes the state derivatives into ``c.dx`` and the
    signals that later families read (signal-flow order: :data:`tac.grid.batch.devices.ORDER`).
    """

    model: ClassVar[str]
    states: ClassVar[tuple[str, ...]] = ()
    limits: ClassVar[dict[str, tuple[str, str]]] = {}

    def __init__(self, m) -> None:
        self.m = m
        self.p = m.p[self.model]
        self.idx = m.idx[self.model]
        self.n = m.pd.dev[self.model].n

    def s(self, c, state: str):
        """The value of one of this family's states in ``c``."""
        return c.x[self.m.pos_of[(self.model, state)]]

    def set(self, c, **dx) -> None:
        """Write this family's derivatives (by state name) into ``c.dx``."""
        for state, d in dx.items():
            c.dx[self.m.pos_of[(self.model, state)]] = d

    def equations(self, c) -> None:  # pragma: no cover - interface
        raise NotImplementedError


class Ctx:
    """One right-hand-side evaluation: the state ``x`` (list of ``[n, B]``), its derivatives
    ``dx``, the inputs (``q``, the fault, the BusFreq reference angles) and the signals the
    families pass along (``V``, ``omega``, ``te``, ``tm``, ``vf``, ``f_bf``, ...)."""

    def __init__(self, x, q, fault, a_ref, ref_conj, v_guess):
        self.x, self.q, self.fault = x, q, fault
        self.a_ref, self.ref_conj, self.v_guess = a_ref, ref_conj, v_guess
        self.B = x[0].shape[1]
        self.dx = [None] * len(x)
        self.vs_in: dict = {}  # exciter model -> its PSS input [n_exciter, B]
        self.dc_dp = None  # (REECA1 rows, DC modulation) of the IBRDCs
