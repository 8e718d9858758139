"""Model-based coordination (MBC), the paper's baseline: A(q) per switching status (ANDES EIG, or
the batch engine's autograd Jacobian: ``linearisation="batch"``),
Total Action from eigenvalues/eigenvectors (eq. 3), Total Action Sensitivities and the switching
law (eq. 4), the offline superset of scenarios and the online nearest-scenario pick.

    mbc = ModelBasedCoordinator("kundur", "OC2")
    d = mbc.decide(8)                                  # d.q, d.tas, d.S_status
    sup = build_superset("kundur", out="runs/mbc/kundur")
    entry = Superset.load("runs/mbc/kundur").nearest(y01, y02)
"""

from tac.mbc.action import ModalAction, total_action_eig, total_action_vanloan
from tac.mbc.decide import MbcDecision, ModelBasedCoordinator
from tac.mbc.initial import (
    InitialCondition,
    batch_initial_condition,
    batch_initial_conditions,
    initial_condition,
)
from tac.mbc.linear import BatchLinearizer, Linearizer, LinearModel
from tac.mbc.tas import discrete_sensitivities, sensitivities, switching_law

__all__ = [
    "BatchLinearizer",
    "InitialCondition",
    "LinearModel",
    "Linearizer",
    "MbcDecision",
    "ModalAction",
    "ModelBasedCoordinator",
    "batch_initial_condition",
    "batch_initial_conditions",
    "discrete_sensitivities",
    "initial_condition",
    "sensitivities",
    "switching_law",
    "total_action_eig",
    "total_action_vanloan",
]
