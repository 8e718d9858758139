"""Combination search and the coordinator's decision (ROS-free): see `decide`."""

from .decide import METHODS, Coordinator, Decision, decide
from .search import SearchResult, exhaustive, local_search, sequential, sub_combos

__all__ = [
    "METHODS",
    "Coordinator",
    "Decision",
    "SearchResult",
    "decide",
    "exhaustive",
    "local_search",
    "sequential",
    "sub_combos",
]
