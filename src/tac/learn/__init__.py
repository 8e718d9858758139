"""Learning the Total Action: dataset view, features, splits, approximators, training, metrics."""

from .artifact import TAModel, load_model, save_model
from .data import EventTable
from .metrics import event_metrics, spearman, summarize
from .models import EnsembleNet, MLPNet, StructuredNet, TANet, build_net
from .scaling import Scaler, TargetScaler
from .splits import Split, group_kfold, make_split
from .studies import learning_curve, retrain_config, train_on_faults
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
    "build_net",
    "cross_validate",
    "evaluate_model",
    "event_metrics",
    "fit",
    "grid",
    "group_kfold",
    "learning_curve",
    "load_model",
    "make_split",
    "retrain_config",
    "save_model",
    "spearman",
    "summarize",
    "train_net",
    "train_on_faults",
]
