"""C37.118.2 loopback benchmark (ROS-free): 55 synthetic PMUs at 60 fps for 10 s through
tac.c37's Encoder -> Server -> TCP (127.0.0.1) -> Client -> Decoder. Latency: from before
encoding a slot to after its samples are decoded; CPU: thread time of the encode + send and of
the decode to samples. Not yet `tac bench c37 --case wecc179` (issue 29).

    PYTHONPATH=src python scripts/c37_loopback_bench.py
"""

from __future__ import annotations

import time

import numpy as np

from tac.c37.mapping import StreamMap
from tac.c37.stream import Decoder, Encoder
from tac.c37.tcp import Client, Server
from tac.pmu import PmuSample
from tac.pmu.synthetic import SyntheticGrid

N_PMUS, FPS, SECONDS = 55, 60, 10


def quiet(level: int, text: str) -> None:
    pass


def main() -> None:
    grid = SyntheticGrid(n_pmus=N_PMUS, flows_per_pmu=2, seed=1)
    pmus = grid.pmu_configs()
    smap = StreamMap.for_pmus(pmus)
    enc, dec = Encoder(smap, fps=FPS), Decoder(smap, FPS)
    srv = Server(enc.cfg, port=0, say=quiet)
    sent_at: dict[int, float] = {}
    lat: list[float] = []
    got, cpu_cli = [0], [0.0]

    def on_data(f, c) -> None:
        t0 = time.thread_time()
        ss = dec.samples(f, c)
        cpu_cli[0] += time.thread_time() - t0
        got[0] += len(ss)
        lat.append(time.perf_counter() - sent_at[ss[0].seq])

    cli = Client("127.0.0.1", srv.port, on_data=on_data, expected_fps=FPS, say=quiet).start()
    while srv.streaming < 1:
        time.sleep(0.01)
    n, cpu_srv, start = SECONDS * FPS, 0.0, time.perf_counter()
    for k in range(n):
        t = k / FPS
        tr = grid.truth(t)
        batch = [PmuSample(pmu_id=c.pmu_id, seq=k, bus=c.bus, stamp=t,
                           frequency=tr[c.pmu_id].frequency, rocof=tr[c.pmu_id].rocof,
                           vm=tr[c.pmu_id].vm, va=tr[c.pmu_id].va, flow_ids=tuple(c.flows),
                           flows=np.asarray(tr[c.pmu_id].flows)) for c in pmus]
        sent_at[k] = time.perf_counter()
        c0 = time.thread_time()
        for d in enc.concentrate(batch, now=t):
            srv.send(d)
        cpu_srv += time.thread_time() - c0
        time.sleep(max(0.0, start + (k + 1) / FPS - time.perf_counter()))
    time.sleep(0.5)
    cli.stop()
    srv.stop()
    ms = np.array(lat) * 1e3
    print(f"frames={len(ms)} frame_bytes={enc.cfg.data_size()} p50_ms={np.percentile(ms, 50):.3f} "
          f"p99_ms={np.percentile(ms, 99):.3f} max_ms={ms.max():.3f}")
    print(f"cpu: server encode+send {cpu_srv / SECONDS * 100:.1f}% of a core; client decode to "
          f"samples {cpu_cli[0] / SECONDS * 100:.1f}% of a core")
    print(f"c37 pmus={N_PMUS} fps={FPS} lost={n * N_PMUS - got[0]} "
          f"added_p99_ms={np.percentile(ms, 99):.3f}")


if __name__ == "__main__":
    main()
