"""The damping controller (DC) as an ANDES device, ``IBRDC``.

Block diagram (all per unit on the system base, input frequencies in pu of nominal)::

    sig = f_1 - kr * f_2                        (kr = 0: local bus frequency; kr = 1: difference)
    sig -> [ -K * s*Tw / (1 + s*Tw) ] -> [ (1+sT1)/(1+sT2) ] -> [ (1+sT3)/(1+sT4) ] -> [Vmin, Vmax] -> P_osc
    REECA1.Pref += u * q * P_osc                (P_ref = q * P_osc + Pbar_ref)

``q`` is a parameter that may be changed (in place) at any instant of a time-domain simulation; the
DAE picks it up at the next step. The sign makes ``K > 0`` a damping gain: the IBR injects less
power while its (washed-out) input frequency is high.

Registered with ANDES as the module ``andes.models.tacdc`` (see :func:`register`), which is the
documented way to add a model (``andes.models.file_classes``). Its generated code is made by
:mod:`tac.grid.andes_codegen` (set-up, or the first load, under a lock), never lazily by ANDES.
"""

from __future__ import annotations

import sys
import types

_REGISTERED = False
MODEL_NAME = "IBRDC"


def _build_class():
    from andes.core import Algeb, ConstService, ExtAlgeb, IdxParam, Model, ModelData, NumParam
    from andes.core.block import GainLimiter, LeadLag, Washout

    class IBRDCData(ModelData):
        def __init__(self):
            super().__init__()
            self.ree = IdxParam(
                tex_name="ree",
                model="RenExciter",
                mandatory=True,
                info="REECA1 (renewable exciter) whose Pref is modulated",
            )
            self.busf1 = IdxParam(
                tex_name="busf1",
                model="FreqMeasurement",
                mandatory=True,
                info="BusFreq device of the (local) input bus",
            )
            self.busf2 = IdxParam(
                tex_name="busf2",
                model="FreqMeasurement",
                mandatory=True,
                info="BusFreq device of the remote bus (used when kr=1)",
            )
            self.kr = NumParam(
                tex_name="kr", default=0.0, info="1: input f1 - f2; 0: input f1 only"
            )
            self.K = NumParam(
                tex_name="K", default=10.0, info="gain (pu power / pu frequency), > 0 damps"
            )
            self.Tw = NumParam(
                tex_name="Tw", default=5.0, info="washout time constant", unit="s", non_zero=True
            )
            self.T1 = NumParam(tex_name="T1", default=0.0, info="lead 1", unit="s")
            self.T2 = NumParam(tex_name="T2", default=0.0, info="lag 1", unit="s")
            self.T3 = NumParam(tex_name="T3", default=0.0, info="lead 2", unit="s")
            self.T4 = NumParam(tex_name="T4", default=0.0, info="lag 2", unit="s")
            self.Vmax = NumParam(
                tex_name="Vmax", default=0.5, info="P_osc upper limit (pu sys base)"
            )
            self.Vmin = NumParam(
                tex_name="Vmin", default=-0.5, info="P_osc lower limit (pu sys base)"
            )
            self.q = NumParam(
                tex_name="q", default=0.0, info="switch status, 0 or 1 (changed at run time)"
            )

    class IBRDC(IBRDCData, Model):
        """IBR damping controller modulating REECA1.Pref (TAC)."""

        def __init__(self, system, config):
            IBRDCData.__init__(self)
            Model.__init__(self, system, config)
            self.group = "Experimental"
            self.flags.tds = True

            self.f1 = ExtAlgeb(
                model="FreqMeasurement",
                src="f",
                indexer=self.busf1,
                export=False,
                info="input bus frequency",
            )
            self.f2 = ExtAlgeb(
                model="FreqMeasurement",
                src="f",
                indexer=self.busf2,
                export=False,
                info="remote bus frequency",
            )
            self.KT = ConstService(
                tex_name="KT", v_str="-K * Tw", info="washout gain so that DC gain is -K"
            )
            self.sig = Algeb(
                tex_name="sig",
                v_str="f1 - kr * f2",
                e_str="f1 - kr * f2 - sig",
                info="input signal",
            )
            self.WO = Washout(u=self.sig, T=self.Tw, K=self.KT, info="washout")
            self.LL1 = LeadLag(u=self.WO_y, T1=self.T1, T2=self.T2, info="lead-lag 1")
            self.LL2 = LeadLag(u=self.LL1_y, T1=self.T3, T2=self.T4, info="lead-lag 2")
            self.OUT = GainLimiter(
                u=self.LL2_y, K=1, R=1, lower=self.Vmin, upper=self.Vmax, info="output limiter"
            )
            self.Posc = Algeb(
                tex_name="Posc", v_str="0", e_str="OUT_y - Posc", info="P_osc (before switch)"
            )
            # q enters through an algebraic copy so that the Jacobian entry d(Pref)/d(Posc) = qv
            # is re-evaluated (a parameter-only entry would be frozen as a constant at setup)
            self.qv = Algeb(tex_name="q_v", v_str="q", e_str="q - qv", info="switch status (copy)")
            self.Pext = ExtAlgeb(
                model="RenExciter",
                src="Pref",
                indexer=self.ree,
                e_str="u * qv * Posc",
                info="added to REECA1 Pref",
            )

    return IBRDC


def register() -> None:
    """Make ``IBRDC`` known to ANDES (idempotent); call before ``andes.load``."""
    global _REGISTERED
    if _REGISTERED:
        return
    import andes.models as am

    cls = _build_class()
    mod = types.ModuleType("andes.models.tacdc")
    mod.IBRDC = cls
    cls.__module__ = "andes.models.tacdc"
    sys.modules["andes.models.tacdc"] = mod
    if not any(name == "tacdc" for name, _ in am.file_classes):
        # after the renewable exciters it modulates, before COI
        pos = next(i for i, (n, _) in enumerate(am.file_classes) if n == "coi")
        am.file_classes.insert(pos, ("tacdc", [MODEL_NAME]))
    _REGISTERED = True
