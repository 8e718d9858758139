"""The device families of the batch engine, one module each (states, parameters, equations).

:data:`ORDER` is the signal-flow order of one right-hand side: after the network solve
(:class:`Genrou.source`, :class:`REGCA1.current`) and the stator (:meth:`Genrou.stator`), each
family's ``equations`` reads the signals of the ones before it. Adding a device model: one
module here, its entry in :data:`ORDER`, and its parameter list in
``tac.grid.batch.plantdata.READ``.
"""

from tac.grid.batch.devices.busfreq import BusFreq
from tac.grid.batch.devices.converter import REECA1, REGCA1
from tac.grid.batch.devices.dc import IBRDC
from tac.grid.batch.devices.exciters import ESDC2A, ESST3A, EXDC2, EXST1
from tac.grid.batch.devices.genrou import Genrou
from tac.grid.batch.devices.governors import IEEEG1, TGOV1
from tac.grid.batch.devices.pss import ST2CUT

ORDER = (BusFreq, TGOV1, IEEEG1, ST2CUT, EXDC2, ESDC2A, EXST1, ESST3A, Genrou, IBRDC, REECA1,
         REGCA1)
FAMILIES = {f.model: f for f in ORDER}

__all__ = ["FAMILIES", "ORDER"]
