"""`c37_server` node: the plant's PMU samples (grid/pmu_batch, signed by the plant) served as
IEEE C37.118.2 over TCP: one concentrated stream (every PMU's block in one frame, as a PDC
forwards them) on ``port`` and, with ``per_pmu_base_port``, one stream per PMU. Command frames
are answered (data on/off, CFG-1/CFG-2, header). The policy is tac.c37.app.ServeApp's, the
protocol tac.c37's; this node wires them."""

from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from tac.c37 import frames as fr
from tac.c37.app import ServeApp
from tac.c37.mapping import StreamMap
from tac.c37.stream import Encoder
from tac.c37.tcp import Server
from tac.grid import load_case
from tac.runtime import topics
from tac.runtime.auth import KEY_PLANT, PMU_BATCH, MessageVerifier
from tac.runtime.effects import Dropped
from tac.runtime.plant import fleet_configs
from tac_c37 import ros_say
from tac_msgs.msg import PmuBatch
from tac_ros import qos
from tac_ros.convert import now_s
from tac_ros.diagnostics import Diagnostics
from tac_ros.effects import EffectRunner
from tac_ros.node import declare_params, run_node
from tac_ros.params import C37ServerParams
from tac_ros.security import trusted_for


class C37ServerNode(Node):
    def __init__(self, node_name: str = "c37_server", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_params(self, C37ServerParams)
        pmus = fleet_configs(load_case(p.case), p.pmu_config)
        self.pmus = {c.pmu_id: c for c in pmus}
        self.fps = pmus[0].fps
        self.map = StreamMap.for_pmus(pmus, format=p.format, freq_format=p.freq_format or None,
                                      pdc_idcode=p.pdc_idcode, time_quality=p.time_quality)
        self.enc = Encoder(self.map, self.fps, wait_s=p.wait_s, soc_offset_s=p.soc_offset_s)
        self.diag = Diagnostics(self)
        keys = trusted_for(self, self.diag, p, [KEY_PLANT], "PMU batches are served unchecked")
        self.app = ServeApp(self.pmus, self.enc, None if keys is None else
                            MessageVerifier(PMU_BATCH, keys, p.auth_window_s))
        self.run = EffectRunner(self, self.diag, {})
        log = self.get_logger()
        say = ros_say(log)

        def on_error(peer: str, e: fr.C37Error) -> None:  # (a server thread: said at once)
            self.run([Dropped(f"c37 {peer}", f"{e.kind}: {e}")])

        header = self.enc.header()
        self.server = Server(self.enc.cfg, fr.decode(header), host=p.host, port=p.port,
                             say=say, on_error=on_error, name="c37 concentrated")
        self.pmu_servers: dict[str, Server] = {}
        if p.per_pmu_base_port:
            for i, c in enumerate(pmus):
                cfg = self.enc.pmu_cfgs[c.pmu_id]
                self.pmu_servers[c.pmu_id] = Server(
                    cfg, fr.decode(self.enc.header(pmu_id=c.pmu_id)), host=p.host,
                    port=p.per_pmu_base_port + i, say=say, on_error=on_error,
                    name=f"c37 {c.pmu_id}")
        self.create_subscription(PmuBatch, topics.PMU_BATCH, self._on_batch, qos.pmu(False))
        self.create_timer(p.diagnostics_period_s, self._diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        log.info(f"c37_server up: {len(pmus)} PMUs at {self.fps} fps, concentrated stream "
                 f"ID code {p.pdc_idcode} on {self.server.host}:{self.server.port}"
                 + (f", per-PMU ports {p.per_pmu_base_port}..{p.per_pmu_base_port + len(pmus) - 1}"
                    if p.per_pmu_base_port else ""))

    @property
    def port(self) -> int:
        return self.server.port

    def _on_batch(self, msg: PmuBatch) -> None:
        served, fx = self.app.on_batch(msg, now_s(self))
        self.run(fx)
        for data in served.concentrated:
            self.server.send(data)
        for pmu_id, s in served.per_pmu:
            srv = self.pmu_servers.get(pmu_id)
            if srv is not None and srv.streaming:
                data = self.app.single(s)
                if data is not None:
                    srv.send(data)

    def values(self) -> dict:
        a = self.app
        return {"batches": a.batches, "samples": a.samples, "frames_sent": a.frames,
                "clients": self.server.clients, "streaming": self.server.streaming,
                "per_pmu_clients": sum(s.clients for s in self.pmu_servers.values()),
                "late": self.enc.late, "absent_blocks": self.enc.absent,
                "dropped_total": self.diag.dropped,
                "process_cpu_s": round(time.process_time(), 3)}

    def _diagnostics(self) -> None:
        self.diag.publish(DiagnosticStatus.OK, f"serving C37.118.2 on port {self.port}",
                          self.values())

    def destroy_node(self) -> None:
        self.server.stop()
        for s in self.pmu_servers.values():
            s.stop()
        super().destroy_node()


NODE_CLASS = C37ServerNode


def main(args: list[str] | None = None) -> int:
    return run_node(C37ServerNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
