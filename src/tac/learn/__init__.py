"""Learning the Total Action: dataset view, features, splits, approximators, training, metrics."""

from .artifact import TAModel, load_model, save_model
from .data import EventTable, all_combos, combo_codes
from .features import Scaler, TargetScaler
from .metrics import event_metrics, summarize
from .models import EnsembleNet, MLPNet, StructuredNet, TANet, build_net
from .splits import Split, group_kfold, make_split
from .training import TrainConfig, cross_validate, evaluate_model, fit, grid, train_net

__all__ = [
    "EnsembleNet",
    "EventTable",
    "MLPNet",
    "Scaler",
    "Split",
    "StructuredNet",
    "TAModel",
    "TANet",
    "TargetScaler",
    "TrainConfig",
    "all_combos",
    "build_net",
    "combo_codes",
    "cross_validate",
    "evaluate_model",
    "event_metrics",
    "fit",
    "grid",
    "group_kfold",
    "load_model",
    "make_split",
    "save_model",
    "summarize",
    "train_net",
]
