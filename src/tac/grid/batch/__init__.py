"""Batched simulation engine: the plant's DAE in torch, vectorised over combinations and faults.

``BatchPlant.build(case, oc)`` reads one (case, OC) from ANDES; ``run_events`` integrates every
(fault, combination) of it at once; ``BatchEngine`` is the steppable single-sample view with the
:class:`tac.grid.engine.Engine` interface.
"""

from tac.grid.batch.run import BatchPlant, run_events

__all__ = ["BatchPlant", "run_events"]
