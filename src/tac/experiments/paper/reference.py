"""The paper's numbers (docs/PAPER.md), WECC/wNAPS in PowerFactory."""

from __future__ import annotations

PAPER = {
    "ta": {  # fault bus -> scheme -> (TA, reduction % vs no DC)
        157: {"no DC": (1.241, 0.0), "fixed set": (0.998, 19.6), "DIC": (0.328, 73.5),
              "MBC": (0.500, 59.7)},
        69: {"no DC": (0.840, 0.0), "fixed set": (0.998, -18.8), "DIC": (0.295, 64.9),
             "MBC": (0.473, 43.7)},
        57: {"fixed set": (None, 21.6), "DIC": (None, 38.7)},
    },
    "cases": {("OC2", 107): "DIC picks the best combination",
              ("OC10", 154): "DIC picks the best combination",
              ("OC6", 85): "DIC picks a near-best combination"},
    "corridor_spearman_pct": 95.7,
    "corridor": {"train": [13, 7], "test": [28, 27, 6]},
    "mape_vs_ocs": "improves markedly beyond 6 OCs",
    "decision_ms": 78.0,
    "decision_setup": "128 predictions + argmin, TensorFlow, GTX 1650, mean of 1,000 tests",
    "delay_vs_fc_pct": {0.149: 41.4, 2.0: 23.8},
    "delay_loss": "never worse than the base case",
    "system": "its wNAPS in DIgSILENT PowerFactory",
    "approximator": "an MLP of 3-6 hidden layers of 3000-5000 units trained with SGD on MSE",
}
PAPER_CASE = "wecc179"  # the only case the paper's numbers are shown beside


def paper_case(case_id: str) -> bool:
    """Whether the paper's numbers apply to this case."""
    return case_id == PAPER_CASE
