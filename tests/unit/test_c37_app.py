"""The C37 nodes' role applications (tac.c37.app), without ROS: the server takes only the
plant's signed, well-formed batches and encodes their samples; the client counts every
malformed frame and reports each kind at most once per period."""

from __future__ import annotations

import copy
from types import SimpleNamespace as NS

import numpy as np
import pytest

from tac.c37 import frames as fr
from tac.c37.app import REPORT_EVERY_S, ReadApp, ServeApp, checked_map
from tac.c37.mapping import StreamMap
from tac.c37.stream import Decoder, Encoder
from tac.errors import ConfigError
from tac.grid import load_case
from tac.pmu import PmuSample
from tac.runtime import pmu_batch
from tac.runtime.auth import PMU_BATCH, MessageVerifier, Signer, sign_message
from tac.runtime.effects import Dropped, Refused
from tac.runtime.plant import fleet_configs

PMUS = fleet_configs(load_case("kundur"), None)
T = 10.0


def _batch(t=T):
    empty = {k: [] for k in ("pmu_ids", "stamp_sec", "stamp_nanosec", "seq", "bus",
                             "frequency_hz", "rocof_hz_s", "voltage_pu", "voltage_angle_rad",
                             "stat", "flow_count", "flow_ids", "flow_mw")}
    m = NS(header=NS(stamp=NS(sec=0, nanosec=0), frame_id=""), key_id="", signature=b"",
           **empty)
    samples = [PmuSample(pmu_id=c.pmu_id, seq=600, bus=c.bus, stamp=t, frequency=60.01,
                         rocof=0.0, vm=1.0, va=0.1, flow_ids=tuple(c.flows),
                         flows=np.full(len(c.flows), 100.0), stat=0) for c in PMUS]
    return pmu_batch.pack(samples, t, m)


def _serve(verifier):
    smap = StreamMap.for_pmus(PMUS)
    return ServeApp({c.pmu_id: c for c in PMUS}, Encoder(smap, PMUS[0].fps, wait_s=0.0),
                    verifier)


def test_the_server_takes_only_the_plants_batches():
    plant = Signer.generate()
    app = _serve(MessageVerifier(PMU_BATCH, {"plant": plant.public_key}))
    served, fx = app.on_batch(_batch(), T)  # unsigned
    assert [type(e) for e in fx] == [Refused] and not served.concentrated
    forged = sign_message(Signer.generate(), PMU_BATCH, _batch())
    served, fx = app.on_batch(forged, T)
    assert "wrong key id" in fx[0].reason and not served.concentrated
    good = sign_message(plant, PMU_BATCH, _batch())
    served, fx = app.on_batch(good, T)
    assert fx == [] and len(served.concentrated) == 1 and len(served.per_pmu) == len(PMUS)
    assert fr.decode(served.concentrated[0], app.enc.cfg).idcode == 65000
    broken = copy.deepcopy(good)
    broken.seq = list(broken.seq)[:-1]  # a layout the batch check refuses (before the key)
    served, fx = app.on_batch(broken, T)
    assert [type(e) for e in fx] == [Dropped] and app.batches == 1


def test_the_client_counts_every_malformed_frame_and_reports_each_kind_per_period():
    smap = StreamMap.for_pmus(PMUS)
    app = ReadApp(smap, Decoder(smap, PMUS[0].fps), "c37://x:1")
    said = [app.on_error(fr.CrcError("crc 0x0000, computed 0x1234"), 0.01 * i)
            for i in range(50)]
    assert len(said[0]) == 1 and isinstance(said[0][0], Dropped) and not any(said[1:])
    assert app.on_error(fr.SyncError("no sync word"), 0.5)  # another kind: at once
    later = app.on_error(fr.CrcError("again"), REPORT_EVERY_S + 0.1)
    assert "(49 more since the last report)" in later[0].reason
    assert app.values()["malformed.crc"] == 51 and app.values()["malformed_total"] == 52


def test_a_mapping_is_checked_against_the_case():
    pmus = {c.pmu_id: c for c in PMUS}
    smap = StreamMap.for_pmus(PMUS)
    assert checked_map(smap, pmus, "m.yaml") is smap
    bad = StreamMap(pmus=[smap.pmus[0].model_copy(update={"pmu_id": "nope"}), *smap.pmus[1:]])
    with pytest.raises(ConfigError, match="m.yaml: PMU 'nope' is not a PMU of the case"):
        checked_map(bad, pmus, "m.yaml")
