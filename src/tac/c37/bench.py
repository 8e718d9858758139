"""`tac bench c37 --case wecc179`: the case's PMUs (WECC-179: 55 at 60 fps) for ``--seconds``
through tac.c37's Encoder -> Server -> TCP (127.0.0.1) -> Client -> Decoder, ROS-free: what
c37_server and c37_client add between the plant's batch and the supervisor's. Values: a
synthetic swing per PMU (tac.pmu.synthetic), the case's buses and line flows. Latency: from
before encoding a slot to after its samples are decoded; lost: samples sent but not decoded;
CPU: thread time of the encode + send (the server's stream) and of the decode to samples (the
client's), in % of one core. Last line: ``c37 pmus=.. fps=.. lost=.. added_p99_ms=..``."""

from __future__ import annotations

import time

import numpy as np

from tac.c37.mapping import StreamMap
from tac.c37.stream import Decoder, Encoder
from tac.c37.tcp import Client, Server
from tac.pmu import PmuSample


def quiet(level: int, text: str) -> None:
    pass


def bench(case_name: str = "wecc179", seconds: float = 10.0, fmt: str = "float") -> dict:
    from tac.grid import load_case
    from tac.runtime.plant import fleet_configs

    pmus = fleet_configs(load_case(case_name))
    fps = int(pmus[0].fps)
    smap = StreamMap.for_pmus(pmus, format=fmt)
    enc, dec = Encoder(smap, fps=fps), Decoder(smap, fps)
    srv = Server(enc.cfg, port=0, say=quiet)
    sent_at: dict[int, float] = {}
    lat: list[float] = []
    got, cpu_cli = [0], [0.0]

    def on_data(f, c) -> None:
        t0 = time.thread_time()
        ss = dec.samples(f, c)
        cpu_cli[0] += time.thread_time() - t0
        got[0] += len(ss)
        if ss:
            lat.append(time.perf_counter() - sent_at[ss[0].seq])

    cli = Client("127.0.0.1", srv.port, on_data=on_data, expected_fps=fps, say=quiet).start()
    deadline = time.monotonic() + 10.0
    while srv.streaming < 1:
        if time.monotonic() > deadline:
            raise RuntimeError("bench c37: the client never turned the stream on")
        time.sleep(0.01)
    n, cpu_srv, start = int(seconds * fps), 0.0, time.perf_counter()
    phase = np.linspace(0.0, np.pi, len(pmus))
    for k in range(n):
        t = k / fps
        swing = 0.05 * np.sin(2 * np.pi * 0.4 * t + phase)  # an inter-area swing, Hz
        batch = [PmuSample(pmu_id=c.pmu_id, seq=k, bus=c.bus, stamp=t,
                           frequency=60.0 + swing[i], rocof=0.1 * np.cos(phase[i]),
                           vm=1.0 + 0.01 * swing[i], va=swing[i], flow_ids=tuple(c.flows),
                           flows=np.full(len(c.flows), 100.0 + 50 * swing[i]))
                 for i, c in enumerate(pmus)]
        sent_at[k] = time.perf_counter()
        c0 = time.thread_time()
        for d in enc.concentrate(batch, now=t):
            srv.send(d)
        cpu_srv += time.thread_time() - c0
        time.sleep(max(0.0, start + (k + 1) / fps - time.perf_counter()))
    time.sleep(0.5)
    cli.stop()
    srv.stop()
    ms = np.array(lat) * 1e3 if lat else np.array([np.nan])
    return {"case": case_name, "pmus": len(pmus), "fps": fps, "frames": len(lat),
            "frame_bytes": enc.cfg.data_size(), "lost": n * len(pmus) - got[0],
            "p50_ms": float(np.percentile(ms, 50)), "p99_ms": float(np.percentile(ms, 99)),
            "max_ms": float(np.max(ms)), "server_cpu_pct": cpu_srv / seconds * 100,
            "client_cpu_pct": cpu_cli[0] / seconds * 100, "format": fmt, "seconds": seconds}


def cmd_bench_c37(a) -> int:
    r = bench(a.case, a.seconds, a.format)
    print(f"case {r['case']}: {r['pmus']} PMUs at {r['fps']} fps for {r['seconds']:g} s, one "
          f"concentrated stream ({r['format']}, {r['frame_bytes']} bytes a frame) over "
          f"127.0.0.1")
    print(f"frames={r['frames']} p50_ms={r['p50_ms']:.3f} p99_ms={r['p99_ms']:.3f} "
          f"max_ms={r['max_ms']:.3f}")
    print(f"cpu per stream: server encode+send {r['server_cpu_pct']:.1f}% of a core; client "
          f"decode to samples {r['client_cpu_pct']:.1f}% of a core")
    print(f"c37 pmus={r['pmus']} fps={r['fps']} lost={r['lost']} "
          f"added_p99_ms={r['p99_ms']:.3f}")
    return 0


def register(cli) -> None:
    p = cli.command("bench", "c37", help="IEEE C37.118.2 out and in over loopback: the case's "
                    "PMUs through c37_server's encoder and c37_client's decoder (latency added, "
                    "loss, CPU per stream)", func=cmd_bench_c37)
    p.add_argument("--case", default="wecc179")
    p.add_argument("--seconds", type=float, default=10.0, help="streamed (default 10)")
    p.add_argument("--format", choices=("float", "int16"), default="float")
