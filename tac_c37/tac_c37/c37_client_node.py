"""`c37_client` node: reads an IEEE C37.118.2 server (a PMU, a PDC, `c37_server`) over TCP and
publishes its data as grid/pmu_batch, signed with the plant's key (the supervisor takes it as
the plant's), and grid/pmu/<id> when asked. A mapping file (tac.c37.mapping.StreamMap) ties
the stream's ID codes and channel names to the case's PMU ids; STAT and time quality become
the sample's stat. Malformed frames are counted and reported on /diagnostics with the reason;
a lost connection is retried with backoff (said in the log). The policy is
tac.c37.app.ReadApp's, the protocol tac.c37's; this node wires them."""

from __future__ import annotations

import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from tac.c37 import frames as fr
from tac.c37.app import ReadApp, checked_map
from tac.c37.mapping import StreamMap
from tac.c37.stream import Decoder
from tac.c37.tcp import Client
from tac.grid import load_case
from tac.runtime import pmu_batch, topics
from tac.runtime.auth import KEY_PLANT, PMU_BATCH, sign_message
from tac.runtime.plant import fleet_configs
from tac_c37 import ros_say
from tac_msgs.msg import PmuBatch, PmuSample
from tac_ros import qos
from tac_ros.convert import now_s
from tac_ros.diagnostics import Diagnostics
from tac_ros.effects import EffectRunner
from tac_ros.messages import sample_msg
from tac_ros.node import declare_params, run_node
from tac_ros.params import C37ClientParams
from tac_ros.security import keys_for


class C37ClientNode(Node):
    def __init__(self, node_name: str = "c37_client", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_params(self, C37ClientParams)
        pmus = fleet_configs(load_case(p.case), p.pmu_config)
        self.pmus = {c.pmu_id: c for c in pmus}
        self.fps = pmus[0].fps
        if p.mapping:
            smap = checked_map(StreamMap.load(p.mapping), self.pmus, p.mapping)
        else:
            smap = StreamMap.for_pmus(pmus)
        self.map = smap
        self.dec = Decoder(smap, self.fps, soc_offset_s=p.soc_offset_s)
        self.where = f"c37://{p.host}:{p.port}"
        self.app = ReadApp(smap, self.dec, self.where)
        self.diag = Diagnostics(self)
        self.keys = keys_for(self, self.diag, p, KEY_PLANT, [],
                             "PMU batches go unsigned (a supervisor holding keys refuses them)")
        self.signer = self.keys.signer if self.keys is not None else None
        self.batch_pub = self.create_publisher(PmuBatch, topics.PMU_BATCH, qos.pmu(False))
        self.pmu_pubs = {pid: self.create_publisher(PmuSample, topics.pmu(pid), qos.pmu(False))
                         for pid in smap.by_id()} if p.per_pmu_topics else {}
        self.run = EffectRunner(self, self.diag, {})
        self.lock = threading.Lock()  # the client's thread and the executor's share the app
        log = self.get_logger()
        self.client = Client(p.host, p.port, on_data=self._on_data, on_error=self._on_error,
                             on_config=self._on_config, on_header=self._on_header,
                             expected_fps=self.fps, say=ros_say(log),
                             backoff_s=p.backoff_s, backoff_max_s=p.backoff_max_s,
                             name="c37_client")
        self.create_timer(p.diagnostics_period_s, self._diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        log.info(f"c37_client up: reading {p.host}:{p.port} for {len(smap.pmus)} PMUs at "
                 f"{self.fps} fps" + (f" (mapping {p.mapping})" if p.mapping else ""))
        self.client.start()

    # -- the client's thread -------------------------------------------------------------------
    def _on_config(self, cfg: fr.ConfigFrame) -> None:
        with self.lock:
            fx = self.app.on_config(cfg)
        self.run(fx)

    def _on_header(self, text: str) -> None:
        self.get_logger().info(f"{self.where}: header: {text[:200]}")

    def _on_data(self, frame: fr.DataFrame, cfg: fr.ConfigFrame) -> None:
        with self.lock:
            samples = self.app.on_data(frame, cfg)
        if not samples:
            return
        msg = pmu_batch.pack(samples, max(now_s(self), 0.0), PmuBatch())
        self.batch_pub.publish(sign_message(self.signer, PMU_BATCH, msg))
        for s in samples:
            pub = self.pmu_pubs.get(s.pmu_id)
            if pub is not None:
                pub.publish(sample_msg(s))

    def _on_error(self, e: fr.C37Error) -> None:
        with self.lock:
            fx = self.app.on_error(e, time.monotonic())
        self.run(fx)

    # -- the executor --------------------------------------------------------------------------
    def values(self) -> dict:
        with self.lock:
            v = self.app.values()
        return {**v, "connected": self.client.connected.is_set(),
                "connects": self.client.connects, "reconnects": self.client.reconnects,
                "frames": self.client.frames, "process_cpu_s": round(time.process_time(), 3)}

    def _diagnostics(self) -> None:
        up = self.client.connected.is_set()
        self.diag.publish(DiagnosticStatus.OK if up else DiagnosticStatus.WARN,
                          f"{self.where}: {'streaming' if up else 'not connected'}",
                          self.values())

    def destroy_node(self) -> None:
        self.client.stop()
        super().destroy_node()


NODE_CLASS = C37ClientNode

def main(args: list[str] | None = None) -> int:
    return run_node(C37ClientNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
