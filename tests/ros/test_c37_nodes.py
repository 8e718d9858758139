"""tac_c37 in-process: signed PmuBatches -> c37_server -> C37.118.2 over loopback TCP ->
c37_client -> signed PmuBatches equal to the input within float32; a malformed frame sent to
the client is counted and reported on /diagnostics with its reason, and the node keeps going."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter

pytestmark = [pytest.mark.ros]

OUT = "c37/pmu_batch"  # the client's batches, remapped off grid/pmu_batch (the server's input)


def _keys(ring, name, *only):
    return [Parameter(k, value=v) for k, v in ring.params(name).items() if not only or k in only]


def _batches(pmus, t0, n, fps=60):
    from tac.pmu import PmuSample

    out = []
    for k in range(n):
        t = t0 + k / fps
        out.append((t, [PmuSample(pmu_id=c.pmu_id, seq=k, bus=c.bus, stamp=t,
                                  frequency=60.0 + 0.01 * np.sin(k / 5 + i), rocof=0.05 * i,
                                  vm=1.0 + 0.001 * i, va=0.1 * i - 0.2, flow_ids=tuple(c.flows),
                                  flows=np.array([100.0 + 10 * j + k for j in
                                                  range(len(c.flows))]), stat=0)
                        for i, c in enumerate(pmus)]))
    return out


def test_server_to_client_round_trip(ros, tac_keys):
    from diagnostic_msgs.msg import DiagnosticArray
    from tac_c37.c37_client_node import C37ClientNode
    from tac_c37.c37_server_node import C37ServerNode

    from tac.grid import load_case
    from tac.runtime import pmu_batch, topics
    from tac.runtime.auth import (
        KEY_PLANT,
        PMU_BATCH,
        MessageVerifier,
        load_signer,
        load_trusted,
        sign_message,
    )
    from tac.runtime.clock import to_ns
    from tac.runtime.plant import fleet_configs
    from tac_msgs.msg import PmuBatch
    from tac_ros import qos

    pmus = fleet_configs(load_case("kundur"), None)
    srv = ros.add(C37ServerNode(context=ros.context, parameter_overrides=[
        Parameter("case", value="kundur"), Parameter("port", value=0),
        Parameter("per_pmu_base_port", value=0),
        *_keys(tac_keys, "plant", "trusted_keys")]))
    cli = ros.add(C37ClientNode(
        context=ros.context, cli_args=["--ros-args", "-r", f"{topics.PMU_BATCH}:={OUT}"],
        parameter_overrides=[Parameter("case", value="kundur"),
                             Parameter("port", value=srv.port), Parameter("backoff_s", value=0.1),
                             *_keys(tac_keys, "plant")]))
    probe = ros.node("probe")
    plant = load_signer(tac_keys.private("plant"))
    pub = probe.create_publisher(PmuBatch, topics.PMU_BATCH, qos.pmu(False))
    got, diags = [], []
    probe.create_subscription(PmuBatch, OUT, got.append, qos.pmu(False))
    probe.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                              lambda m: diags.extend(m.status), qos.RELIABLE)
    assert ros.spin_until(lambda: srv.server.streaming == 1 and pub.get_subscription_count() > 0
                          and probe.count_publishers(OUT) > 0, 10.0)
    ros.spin_for(0.3)
    t0 = round(time.time() * 60) / 60  # wall-clock stamps: the nodes' clock (no /clock here)
    sent = _batches(pmus, t0, 30)
    for t, samples in sent:
        pub.publish(sign_message(plant, PMU_BATCH, pmu_batch.pack(samples, t, PmuBatch())))
        ros.spin_for(1 / 60)
    assert ros.spin_until(lambda: sum(len(m.pmu_ids) for m in got) >= 29 * len(pmus), 10.0), \
        (srv.values(), cli.values())
    # signed as the plant, and every sample equal within float32
    ver = MessageVerifier(PMU_BATCH, load_trusted(tac_keys.dir, [KEY_PLANT]), 60.0)
    byid = {c.pmu_id: c for c in pmus}
    expect = {(s.pmu_id, round(s.stamp * 60)): s for _, ss in sent for s in ss}
    n = 0
    for m in got:
        assert ver.check(KEY_PLANT, m, to_ns(time.time())) is None
        for pid, s, why in pmu_batch.unpack(m, byid):
            assert why == ""
            e = expect[(pid, round(s.stamp * 60))]
            assert abs(s.stamp - e.stamp) < 1e-6
            assert abs(s.frequency - e.frequency) < 1e-5 and abs(s.rocof - e.rocof) < 1e-6
            assert abs(s.vm - e.vm) < 1e-6 and abs(s.va - e.va) < 1e-6
            np.testing.assert_allclose(s.flows, e.flows, rtol=1e-6)
            assert s.flow_ids == e.flow_ids and s.stat == 0
            n += 1
    assert n >= 29 * len(pmus)
    assert srv.values()["dropped_total"] == 0 and cli.values()["malformed_total"] == 0

    # a malformed stream: the client's peer sends garbage and a bad CRC; counted, reported
    lsock = socket.create_server(("127.0.0.1", 0))
    port = lsock.getsockname()[1]
    bad_cli = ros.add(C37ClientNode(
        context=ros.context, cli_args=["--ros-args", "-r", f"{topics.PMU_BATCH}:={OUT}2"],
        parameter_overrides=[Parameter("case", value="kundur"), Parameter("port", value=port),
                             Parameter("backoff_s", value=0.1), *_keys(tac_keys, "plant")]))
    cfg = srv.enc.config()

    def serve():
        c, _ = lsock.accept()
        c.recv(100)
        c.sendall(cfg[:-1] + bytes([cfg[-1] ^ 0xFF]))  # bad CRC
        c.sendall(b"\x00\x01garbage")
        time.sleep(0.5)
        c.close()

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    assert ros.spin_until(lambda: bad_cli.values()["malformed_total"] >= 2
                          and bad_cli.client.reconnects >= 1, 10.0), bad_cli.values()
    th.join(2)
    lsock.close()
    reasons = [kv.value for st in diags for kv in st.values if kv.key == "reason"]
    assert any(r.startswith("crc:") for r in reasons), reasons
    assert any(r.startswith("sync:") for r in reasons), reasons
    assert bad_cli.values()["malformed.crc"] == 1
