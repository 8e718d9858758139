"""Fuzzing every subscribed topic of every node (issue 13, item 7): hypothesis generates
malformed messages (wrong array lengths, NaN / inf / huge values, unknown ids, stamps negative,
unnormalised, from the future, on wall time, out of order and duplicated, replays, forged
signatures) and a probe publishes them, as real messages of the right type, on the real topics
of a running Kundur graph (one process, the plant on ANDES). After each batch: no callback
raised (the test's executor would re-raise it), every malformed message was counted exactly
once by each node that reads the topic (``Diagnostics.dropped`` / ``rejected``) and a
/diagnostics status from that node names the topic; after each topic, the node still does its
work (frames, decisions, applied commands, plant steps). The lockstep barrier's own topics
(ticks and acks) are fuzzed on a graph in lockstep, which must still finish its event.

The graph is built once per module and every example publishes a small batch into it: nodes
are never rebuilt per example. Examples are derandomised (the same each run: CI stays
repeatable); ``TAC_FUZZ_RANDOM=1`` draws new ones, ``TAC_FUZZ_EXAMPLES=N`` sets how many."""

from __future__ import annotations

import itertools
import math
import os
import time

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

pytestmark = [pytest.mark.ros, pytest.mark.andes]

EXAMPLES = int(os.environ.get("TAC_FUZZ_EXAMPLES", "30"))
FUZZ = "fuzz"  #: header.frame_id of the fuzzer's frames and commands (not recorded as the graph's)
FUZZ_SEQ = 2**63  #: PmuSample.seq of the fuzzer's samples (the plant's count up from 0)
_seq = itertools.count(FUZZ_SEQ)


def fuzz(n: int = EXAMPLES):
    """Hypothesis settings of this file: no deadline (ROS round trips), no example database
    (nothing written into the tree), no shrinking (every shrink step would be a ROS round trip:
    the failing batch is printed as drawn), derandomised unless TAC_FUZZ_RANDOM is set."""
    return settings(max_examples=n, deadline=None, database=None,
                    derandomize=not os.environ.get("TAC_FUZZ_RANDOM"),
                    phases=(Phase.explicit, Phase.generate),
                    suppress_health_check=list(HealthCheck), print_blob=True)


# -- values ------------------------------------------------------------------------------------
NAN, INF = math.nan, math.inf
U64 = st.integers(0, 2**64 - 1)
#: not a measurement: inf, or finite but absurd (NaN is a missing value, not malformed)
HUGE = st.one_of(st.sampled_from([INF, -INF, 1e308, -1e308, 1.7976931348623157e308]),
                 st.floats(1.01e6, 1e308), st.floats(-1e308, -1.01e6))
NOT_FINITE = st.sampled_from([NAN, INF, -INF])
#: not a switch state
NOT_Q = st.one_of(st.sampled_from([NAN, INF, -INF, 0.5, -1.0, 2.0, 1e308, 5e-324]),
                  st.floats(allow_nan=True).filter(lambda v: v not in (0.0, 1.0)))
#: not a sim time
NOT_TIME = st.one_of(NOT_FINITE, st.floats(-1e308, -1e-9))
#: a stamp no sender in the graph writes: (how, value)
BAD_STAMP = st.one_of(
    st.tuples(st.just("negative"), st.integers(-(2**31), -1)),
    st.tuples(st.just("nanosec"), st.integers(10**9, 2**32 - 1)),
    st.tuples(st.just("ahead"), st.floats(90.0, 9.0e4)),  # the future, on the same time base
    st.tuples(st.just("wall"), st.just(0)),  # wall time in a sim-time graph
    st.tuples(st.just("max"), st.just(0)),
)
ODD_NAMES = st.one_of(st.sampled_from(["", " ", "pmu999", "dc99", "DC6", "dc6 ", "ü", "a/b",
                                       "x" * 300]),
                      st.text(max_size=12))


def set_stamp(msg, how: str, value, now: float) -> None:
    from builtin_interfaces.msg import Time

    from tac_ros.convert import to_stamp

    if how == "now":
        msg.header.stamp = to_stamp(max(now, 0.0))
    elif how == "negative":
        msg.header.stamp = Time(sec=value, nanosec=0)
    elif how == "nanosec":
        msg.header.stamp = Time(sec=int(now), nanosec=value)
    elif how == "ahead":
        msg.header.stamp = to_stamp(now + value)
    elif how == "old":
        msg.header.stamp = to_stamp(max(now - value, 1e-3))
    elif how == "wall":
        msg.header.stamp = to_stamp(time.time())
    elif how == "max":
        msg.header.stamp = Time(sec=2**31 - 1, nanosec=999_999_999)
    else:
        raise AssertionError(how)


def now_of(node) -> float:
    return node.get_clock().now().nanoseconds * 1e-9


# -- the graph ---------------------------------------------------------------------------------
class Probe:
    """The fuzzer's node: publishers on any topic, /diagnostics and the graph's real messages
    recorded (for replays and for the checks)."""

    def __init__(self, harness, name: str, ns: str = "") -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from tac.runtime import topics
        from tac_ros import qos

        self.h, self.ns = harness, ns
        self.node = harness.node(name)
        self.pubs: dict[str, object] = {}
        self.statuses: list = []  # every DiagnosticStatus received
        self.frames: list = []
        self.commands: dict[str, list] = {}
        keep_all = qos.LOCKSTEP  # reliable, keep all
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                      lambda m: self.statuses.extend(m.status), keep_all)

    def record(self, into: list):
        """A callback keeping the graph's own messages (not the fuzzer's: frame_id FUZZ)."""
        return lambda m: None if m.header.frame_id == FUZZ else into.append(m)

    def name(self, rel: str) -> str:
        from tac.runtime import topics

        return topics.join(self.ns, rel)

    def pub(self, msg_type, rel: str, profile=None):
        from tac_ros import qos

        key = f"{msg_type.__name__} {rel}"
        if key not in self.pubs:
            self.pubs[key] = self.node.create_publisher(msg_type, self.name(rel),
                                                        profile or qos.RELIABLE)
        return self.pubs[key]

    def publish(self, rel: str, msg, readers: int = 1, profile=None) -> None:
        new = f"{type(msg).__name__} {rel}" not in self.pubs
        p = self.pub(type(msg), rel, profile)
        if p.get_subscription_count() < readers:
            assert self.h.spin_until(lambda: p.get_subscription_count() >= readers, 10.0), \
                f"{rel}: fewer than {readers} readers"
        if new:  # the readers must have matched this writer too (a best-effort one would lose
            self.h.spin_for(0.5)  # what comes before); the writer's match is seen first
        p.publish(msg)

    def drops_named(self, node, rel: str) -> int:
        """/diagnostics statuses of ``node`` that name topic ``rel`` (dropped or refused)."""
        name, full = node.get_fully_qualified_name(), self.name(rel)
        return sum(1 for s in self.statuses if s.name == name and any(
            kv.key == "topic" and kv.value in (rel, full) for kv in s.values))


def counted(node) -> int:
    return node.diag.dropped + node.diag.rejected


def expect_counted(probe: Probe, readers: dict, rel: str, n: int, publish,
                   arrived: SampleSpy | None = None) -> None:
    """Publish (``publish()``) ``n`` malformed messages on ``rel``; each node of ``readers``
    ({node: count before}) must count every one exactly once, and say so on /diagnostics
    naming the topic. On a best-effort topic ``publish`` delivers through ``arrived``
    (:meth:`SampleSpy.deliver`): what reached the node, resends included, is the node's to
    count."""
    named = {node: probe.drops_named(node, rel) for node in readers}
    a0 = arrived.n if arrived is not None else 0
    publish()
    h = probe.h
    if arrived is not None:
        n = arrived.n - a0
    for node, before in readers.items():
        assert h.spin_until(lambda nd=node, b=before: counted(nd) >= b + n, 10.0), (
            f"{node.get_fully_qualified_name()} counted {counted(node) - before} of {n} "
            f"malformed messages on {rel}")
        assert h.spin_until(lambda nd=node: probe.drops_named(nd, rel) >= named[nd] + n, 10.0), (
            f"{node.get_fully_qualified_name()}: {probe.drops_named(node, rel) - named[node]} "
            f"of {n} drops on {rel} on /diagnostics")
    for node, before in readers.items():  # and none counted twice
        assert counted(node) == before + n, (node.get_fully_qualified_name(), counted(node),
                                             before, n)


_batch_tag = itertools.count(1)


class SampleSpy:
    """Which of the fuzzer's PmuSamples and PmuBatches reached the supervisor's intake, while
    in a ``with`` block. ``n``: the samples taken in, a fuzzer's PmuBatch counting as the drops
    its frame_id says (:func:`batch_msg`); ``seen``: how often each message came (a sample by
    its seq, a batch by its frame_id).

    The PMU topics are best effort: the transport may lose a message (a reader's queue of 20 on
    a busy host, a writer its reader has not matched yet). :meth:`deliver` therefore sends one
    message at a time and waits until the node has it, sending a lost one again: the test
    decides from what arrived, whatever the machine's speed, and the losses it saw are said
    (``resent``) instead of being assumed below some ratio."""

    #: how long one send may take to reach the node (wall s) before it is sent again, and how
    #: many sends a message gets: a message none of them brings is a failure, not a loss
    WAIT_S, SENDS = 5.0, 6

    def __init__(self, sup) -> None:
        from collections import Counter

        self.sup, self.n, self.resent = sup, 0, 0
        self.seen: Counter = Counter()

    @staticmethod
    def key(msg) -> object:
        return msg.header.frame_id if hasattr(msg, "pmu_ids") else msg.seq

    def __enter__(self) -> SampleSpy:
        app = self.sup.app  # the node's intake: tac.repair.app.SupervisorApp
        take, take_batch = app.sample_of, app.batch_samples

        def spy(pmu, msg, *now):
            if msg.seq >= FUZZ_SEQ:
                self.n += 1
                self.seen[msg.seq] += 1
            return take(pmu, msg, *now)

        def spy_batch(msg, *now, **kw):
            if msg.header.frame_id.startswith(f"{FUZZ}:"):
                self.n += int(msg.header.frame_id.split(":")[1])
                self.seen[msg.header.frame_id] += 1
            return take_batch(msg, *now, **kw)
        app.sample_of, app.batch_samples = spy, spy_batch
        return self

    def deliver(self, probe: Probe, rel: str, msgs: list) -> None:
        """Publish ``msgs`` on ``rel`` in order, each once it is sure the one before arrived."""
        for m in msgs:
            k = self.key(m)
            want = self.seen[k] + 1  # (a duplicate, sent on purpose, is the same message again)
            for _ in range(self.SENDS):
                probe.publish(rel, m)
                if probe.h.spin_until(lambda k=k, w=want: self.seen[k] >= w, self.WAIT_S):
                    break
                self.resent += 1
            else:
                raise AssertionError(f"{rel}: a message ({k}) sent {self.SENDS} times never "
                                     f"reached {self.sup.get_fully_qualified_name()}")

    def __exit__(self, *exc) -> None:
        del self.sup.app.sample_of, self.sup.app.batch_samples  # the class's methods again
        if self.resent:
            print(f"SampleSpy: {self.resent} best-effort sends lost by the transport, sent again")


class Fuzzed:
    """A Kundur graph (the module's: at half real time, no fault scheduled, a long horizon)."""

    def __init__(self, harness, nodes: dict, ns: str = "", probe_name: str = "fuzz_probe") -> None:
        from tac.runtime import topics
        from tac_msgs.msg import PmuFrame, SwitchCommand

        self.h, self.nodes, self.ns = harness, nodes, ns
        self.probe = Probe(harness, probe_name, ns)
        self.sim, self.sup, self.coord = self["grid_sim"], self["supervisor"], self["coordinator"]
        self.dcs = list(self.sim.case.dc_ids)
        self.agents = {dc: self[f"ibr/{dc}/ibr_agent"] for dc in self.dcs}
        self._quiet = 1.5  # sim s before which no fault is injected (see decide)
        p = self.probe
        p.node.create_subscription(PmuFrame, p.name(topics.FRAMES), p.record(p.frames), 50)
        for dc in self.dcs:
            p.commands[dc] = []
            p.node.create_subscription(SwitchCommand, p.name(topics.q_cmd(dc)),
                                       p.record(p.commands[dc]), 50)

    def __getitem__(self, rel: str):
        from tac.runtime import topics

        return self.nodes[topics.join(self.ns, rel)]

    def report_every_refusal(self) -> None:
        """Every refusal on /diagnostics, not one per topic and kind every few seconds: this
        file counts each message's report (the rate limit is test_refusal_log's and
        tests/ros/test_forged_messages.py's)."""
        for node in self.h.nodes:
            if hasattr(node, "diag"):
                node.diag.refusals.period_s = 0.0

    def signers(self) -> dict:
        """The graph's signers by key name (its ring: the folder of every node's keys)."""
        from pathlib import Path

        from tac.runtime.auth import load_signer, ring_names

        ring = Path(self.sim.params.trusted_keys)
        return {n: load_signer(ring / f"{n}.key") for n in ring_names(self.dcs)}

    def spin_until(self, done, timeout: float) -> bool:
        return self.h.spin_until(done, timeout)

    def decide(self, bus: int = 8) -> object:
        """A real fault (now), its decision, every agent applying it, the plant switching."""
        from tac_tools.testing import inject_fault

        before = self.coord.last_decision
        # a second apart: the coordinator needs pre-fault frames for the steady-state flows
        assert self.spin_until(lambda: self.sim.started and self.sim.plant.t > self._quiet, 60.0)
        res = inject_fault(self.h, bus, namespace=self.ns)
        assert res.accepted, res.message
        assert self.spin_until(lambda: self.coord.last_decision is not before, 30.0), \
            "no decision on a real fault"
        d = self.coord.last_decision
        assert list(d.excluded_dc_ids) == [], f"DCs excluded: {list(d.excluded_dc_ids)}"
        assert self.spin_until(lambda: all(a.core.decision_id == d.decision_id
                                           for a in self.agents.values()), 10.0), \
            {dc: a.core.decision_id for dc, a in self.agents.items()}
        want = dict(zip(d.dc_ids, d.q, strict=True))
        assert self.spin_until(lambda: self.sim.plant.plant.engine.q() == want, 10.0), \
            (self.sim.plant.plant.engine.q(), want)
        # the fault is over (a next one may be injected) once the plant has cleared it
        assert self.spin_until(lambda: not self.sim.plant.plant._faults, 10.0)
        self._quiet = self.sim.plant.t + 1.2
        return d


@pytest.fixture(scope="module")
def g():
    from tac_tools.testing import RosHarness, build_graph, require_ros

    require_ros()
    h = RosHarness()  # the EventsExecutor (see RosHarness: a slow machine)
    try:
        nodes = build_graph(h, "kundur", extra={"grid_sim": {
            "fault_bus": 0, "horizon_s": 900.0, "real_time_factor": 0.5,
            "wait_for_graph_s": 60.0}})
        f = Fuzzed(h, nodes)
        f.sup_pp, f.frames_pp = per_pmu_supervisor(h, f.sup, f.probe)
        f.report_every_refusal()
        SIGNERS.update(f.signers())
        assert h.spin_until(lambda: f.sim.started and f.sim.plant.t > 0.5, 90.0), "no start"
        yield f
        assert not f.sim.done, "the plant stopped during the fuzzing"
    finally:
        h.close()


PER_PMU = "/per_pmu"  #: namespace of the module's second supervisor, reading per-PMU topics


def per_pmu_supervisor(h, sup, probe):
    """A supervisor like ``sup`` that reads one topic per PMU (``pmu_intake: per_pmu``): the
    plant's own (so the plant publishes them too), remapped from its namespace
    :data:`PER_PMU`, where its frames go (recorded: returned)."""
    from rclpy.parameter import Parameter

    from tac.runtime import topics
    from tac_msgs.msg import PmuFrame
    from tac_supervisor.supervisor_node import SupervisorNode

    remaps = []
    for pid, _, _ in _pmu_cases(sup):
        remaps += ["-r", f"{topics.join(PER_PMU, topics.pmu(pid))}:={topics.join('', topics.pmu(pid))}"]
    node = h.add(SupervisorNode(context=h.context, namespace=PER_PMU, cli_args=[
        "--ros-args", *remaps], parameter_overrides=[
        Parameter("case", value=sup.params.case),
        Parameter("signing_key", value=sup.params.signing_key),
        Parameter("trusted_keys", value=sup.params.trusted_keys),
        Parameter("pmu_config", value=sup.params.pmu_config),
        Parameter("pmu_intake", value="per_pmu"), Parameter("use_sim_time", value=True)]))
    frames: list = []
    probe.node.create_subscription(PmuFrame, topics.join(PER_PMU, topics.FRAMES),
                                   probe.record(frames), 50)
    return node, frames


# -- PmuBatch, PmuSample -> supervisor ----------------------------------------------------------
def _pmu_cases(sup):
    """(PMU id, bus, flows) of every PMU the supervisor reads."""
    from tac.grid import load_case
    from tac.runtime.plant import fleet_configs

    case = load_case(sup.params.case, check_network=False)
    return [(c.pmu_id, c.bus, tuple(c.flows)) for c in fleet_configs(case, sup.params.pmu_config)]


@st.composite
def bad_sample(draw, pmus, batch: bool = False):
    """(pmu index, defects): a sample of that PMU made malformed by each defect. ``batch``: as
    an entry of a PmuBatch, whose id names its PMU (an unknown one, then) and whose flow values
    follow its flow ids (unequal lengths break the batch's layout: :func:`bad_batch`)."""
    i = draw(st.integers(0, len(pmus) - 1))
    pid, bus, flows = pmus[i]
    kinds = ["frame_id", "bus", "lengths", "flow_id", "value", "stamp"]
    if batch:
        kinds.remove("lengths")
    chosen = draw(st.lists(st.sampled_from(kinds), min_size=1, max_size=3, unique=True))
    d = {}
    known = {p for p, _, _ in pmus}
    for k in chosen:
        if k == "frame_id" and batch:
            d[k] = draw(ODD_NAMES.filter(lambda s: s not in known))
        elif k == "frame_id":
            other = [p for p, _, _ in pmus if p != pid]
            d[k] = draw(st.one_of(st.sampled_from(other), ODD_NAMES).filter(lambda s, p=pid: s != p))
        elif k == "bus":
            d[k] = draw(st.integers(-(2**31), 2**31 - 1).filter(lambda b, b0=bus: b != b0))
        elif k == "lengths":
            n = draw(st.integers(0, 6).filter(lambda n, fl=flows: n != len(fl)))
            d[k] = draw(st.lists(st.floats(allow_nan=True), min_size=n, max_size=n))
        elif k == "flow_id":
            d[k] = draw(st.sampled_from(["unknown", "twice"]))
            d["flow_name"] = draw(ODD_NAMES.filter(lambda s, fl=flows: s not in fl))
        elif k == "value":
            d[k] = (draw(st.integers(0, 3 + len(flows))), draw(HUGE))
        elif k == "stamp":
            d[k] = draw(BAD_STAMP)
    return i, d


def sample_msg(pmu, defects: dict, now: float):
    from tac_msgs.msg import PmuSample

    pid, bus, flows = pmu
    m = PmuSample(seq=next(_seq), bus=bus, frequency_hz=60.0, rocof_hz_s=0.0, voltage_pu=1.0,
                  voltage_angle_rad=0.1, flow_ids=list(flows), flow_mw=[100.0] * len(flows))
    m.header.frame_id = pid
    set_stamp(m, "now", 0, now)
    for k, v in defects.items():
        if k == "frame_id":
            m.header.frame_id = v
        elif k == "bus":
            m.bus = v
        elif k == "lengths":
            m.flow_mw = v
        elif k == "flow_id":
            name = defects["flow_name"]
            if v == "unknown" or not m.flow_ids:
                m.flow_ids, m.flow_mw = [*m.flow_ids, name], [*m.flow_mw, 50.0]
            else:
                m.flow_ids, m.flow_mw = [*m.flow_ids, m.flow_ids[0]], [*m.flow_mw, 50.0]
            if "lengths" in defects:
                m.flow_mw = defects["lengths"]
        elif k == "value":
            j, x = v
            fields = ["frequency_hz", "rocof_hz_s", "voltage_pu", "voltage_angle_rad"]
            mw = list(m.flow_mw)
            if j < 4 or not mw:
                setattr(m, fields[j % 4], x)
            else:
                mw[(j - 4) % len(mw)] = x
                m.flow_mw = mw
        elif k == "stamp":
            set_stamp(m, *v, now)
    return m


#: a broken PmuBatch: a per-sample array of another length, flow counts that do not sum to the
#: flows, a header stamp no plant writes (each: one drop for the whole batch)
BAD_LAYOUT = st.one_of(
    st.tuples(st.just("column"), st.sampled_from(["stamp_sec", "stamp_nanosec", "seq", "bus",
                                                  "frequency_hz", "rocof_hz_s", "voltage_pu",
                                                  "voltage_angle_rad", "stat", "flow_count"]),
              st.integers(-3, 3).filter(bool)),
    st.tuples(st.just("flow_mw"), st.integers(-3, 3).filter(bool)),
    st.tuples(st.just("header"), BAD_STAMP))


@st.composite
def bad_batch(draw, pmus):
    """(entries, layout): a PmuBatch of malformed entries (:func:`bad_sample`), each one drop,
    or with a broken ``layout`` (:data:`BAD_LAYOUT`), one drop for all."""
    entries = draw(st.lists(bad_sample(pmus, batch=True), min_size=1, max_size=4))
    return entries, draw(st.one_of(st.none(), BAD_LAYOUT))


def batch_msg(samples: list, now: float, layout=None, tag: int | None = None):
    """The PmuBatch of PmuSample messages ``samples`` (their fields as columns), with a broken
    ``layout`` if given; header.frame_id ``fuzz:<tag>`` (the drops it must cost, for
    :class:`SampleSpy`; default: one per entry, or one with a layout) and a number of its own."""
    from tac_msgs.msg import PmuBatch

    m = PmuBatch(pmu_ids=[s.header.frame_id for s in samples],
                 stamp_sec=[s.header.stamp.sec for s in samples],
                 stamp_nanosec=[s.header.stamp.nanosec for s in samples],
                 seq=[s.seq for s in samples], bus=[s.bus for s in samples],
                 frequency_hz=[s.frequency_hz for s in samples],
                 rocof_hz_s=[s.rocof_hz_s for s in samples],
                 voltage_pu=[s.voltage_pu for s in samples],
                 voltage_angle_rad=[s.voltage_angle_rad for s in samples],
                 stat=[s.stat for s in samples], flow_count=[len(s.flow_ids) for s in samples],
                 flow_ids=[f for s in samples for f in s.flow_ids],
                 flow_mw=[v for s in samples for v in s.flow_mw])
    set_stamp(m, "now", 0, now)
    if layout is not None and layout[0] == "header":
        set_stamp(m, *layout[1], now)
    elif layout is not None:  # one array longer or shorter than the others make it
        name, delta = ("flow_mw", layout[1]) if layout[0] == "flow_mw" else layout[1:]
        col = list(getattr(m, name))
        shorter = delta < 0 and len(col) >= -delta
        setattr(m, name, col[:delta] if shorter else col + [col[0] if col else 1] * abs(delta))
    n = tag if tag is not None else 1 if layout is not None else len(samples)
    m.header.frame_id = f"{FUZZ}:{n}:{next(_batch_tag)}"  # (unique: SampleSpy.deliver)
    return sign_as("plant", PMU_BATCH_KIND, m)  # its entries are the supervisor's to judge


PMU_BATCH_KIND = "PmuBatch"
SIGNERS: dict = {}  #: key name -> Signer, from the module graph's key ring (fixture g)


def sign_as(name: str, kind: str, msg):
    """Sign ``msg`` as the graph's ``name`` would (a well-formed input must pass the
    authentication to reach the checks behind it; tests/unit/test_message_auth.py fuzzes the
    signed fields)."""
    from tac.runtime import auth

    kinds = {"PmuBatch": auth.PMU_BATCH, "PmuFrame": auth.PMU_FRAME,
             "DcStatus": auth.DC_STATUS, "FaultEvent": auth.FAULT_EVENT}
    return auth.sign_message(SIGNERS.get(name), kinds[kind], msg)


def test_supervisor_drops_and_counts_every_malformed_batch(g):
    """The plant's intake (one PmuBatch per step): each malformed entry is dropped on its own
    (test_supervisor_node: the good ones beside it are taken), a broken batch is dropped whole;
    each drop counted once and named."""

    from tac.runtime import topics

    sup, probe = g.sup, g.probe
    pmus = _pmu_cases(sup)

    @fuzz()
    @given(bad_batch(pmus))
    def run(spec):
        entries, layout = spec
        now = now_of(sup)
        m = batch_msg([sample_msg(pmus[i], d, now) for i, d in entries], now, layout)
        n = 1 if layout is not None else len(entries)
        expect_counted(probe, {sup: counted(sup)}, topics.PMU_BATCH, n,
                       lambda: spy.deliver(probe, topics.PMU_BATCH, [m]), spy)
    with SampleSpy(sup) as spy:
        run()
    frames_still_come(g, probe.frames)


def test_supervisor_drops_and_counts_every_malformed_sample(g):
    """A supervisor reading per-PMU topics (PMUs streaming on their own, a bag replayed):
    every malformed sample dropped, counted once, named; its frames still come."""
    from tac.runtime import topics

    sup, probe = g.sup_pp, g.probe
    pmus = _pmu_cases(sup)

    @fuzz()
    @given(st.lists(bad_sample(pmus), min_size=1, max_size=4))
    def run(batch):
        by_topic: dict[str, list] = {}
        for i, d in batch:
            by_topic.setdefault(topics.pmu(pmus[i][0]), []).append(
                sample_msg(pmus[i], d, now_of(sup)))
        for rel, msgs in by_topic.items():
            expect_counted(probe, {sup: counted(sup)}, rel, len(msgs),
                           lambda r=rel, ms=msgs: spy.deliver(probe, r, ms), spy)
    with SampleSpy(sup) as spy:
        run()
    frames_still_come(g, g.frames_pp)


def frames_still_come(g, frames: list) -> None:
    """Still at work: frames keep coming, complete, and nothing malformed reached them."""
    import numpy as np

    n = len(frames)
    assert g.spin_until(lambda: len(frames) >= n + 30, 20.0), "no frames after the fuzzing"
    last = frames[-1]
    assert np.isfinite(last.values).all() and np.all(np.abs(last.values) < 1e6), list(last.values)


@st.composite
def tolerated_sample(draw, pmus):
    """Inputs a PMU stream can carry: NaN values (missing), STAT data-invalid, an old stamp
    (late), a copy of the same slot (duplicate)."""
    i = draw(st.integers(0, len(pmus) - 1))
    kind = draw(st.sampled_from(["nan", "stat", "old", "dup"]))
    return i, kind, draw(st.floats(0.5, 50.0))


@pytest.mark.parametrize("intake", ["batch", "per_pmu"])
def test_supervisor_accounts_for_missing_late_and_duplicate_samples(g, intake):
    """NaN values and STAT data-invalid are repaired like lost samples (counted invalid), old
    stamps are late (counted), a second sample for a slot is dropped (counted): none is lost
    without a count, none breaks the frames. In a PmuBatch or on per-PMU topics."""
    from tac.runtime import topics
    from tac_msgs.msg import PmuSample

    sup, probe = (g.sup, g.probe) if intake == "batch" else (g.sup_pp, g.probe)
    pmus = _pmu_cases(sup)
    core = sup.sup

    def accounted() -> int:
        return sup.diag.dropped + core.late + sum(s.invalid for s in core.pmu_stats)

    @fuzz()
    @given(st.lists(tolerated_sample(pmus), min_size=1, max_size=4))
    def run(batch):
        before, a0 = accounted(), spy.n
        entries = []
        for i, kind, dt in batch:
            now = now_of(sup)
            m = sample_msg(pmus[i], {}, now)
            if kind == "nan":
                m.frequency_hz = m.voltage_pu = NAN
            elif kind == "stat":
                m.stat = PmuSample.STAT_DATA_INVALID
            elif kind == "old":
                set_stamp(m, "old", dt, now)
            entries += [m, m] if kind == "dup" else [m]
        if intake == "batch":
            spy.deliver(probe, topics.PMU_BATCH, [batch_msg(entries, now_of(sup),
                                                            tag=len(entries))])
        else:
            for m in entries:
                spy.deliver(probe, topics.pmu(m.header.frame_id), [m])
        n = spy.n - a0  # (a copy taken for its slot displaces the real sample: that one counts)
        assert g.spin_until(lambda: accounted() >= before + n, 10.0), (accounted() - before, n)
    with SampleSpy(sup) as spy:
        run()
    frames_still_come(g, probe.frames if intake == "batch" else g.frames_pp)


# -- PmuFrame, FaultEvent -> coordinator ---------------------------------------------------------
@st.composite
def bad_frame(draw):
    kinds = ["values_len", "quality_len", "dup_channel", "quality_code", "nan_quality", "value",
             "stamp"]
    chosen = draw(st.lists(st.sampled_from(kinds), min_size=1, max_size=3, unique=True))
    d = {}
    for k in chosen:
        if k in ("values_len", "quality_len"):
            d[k] = draw(st.integers(-5, 5).filter(bool))
        elif k == "dup_channel":
            d[k] = draw(st.integers(0, 10**6))
        elif k == "quality_code":
            d[k] = (draw(st.integers(0, 10**6)), draw(st.integers(5, 254)))
        elif k == "nan_quality":
            d[k] = (draw(st.integers(0, 10**6)), draw(st.sampled_from([0, 1, 2, 3, 4])))
        elif k == "value":
            d[k] = (draw(st.integers(0, 10**6)), draw(HUGE))
        elif k == "stamp":
            d[k] = draw(BAD_STAMP)
    return d


def frame_msg(real, d: dict, now: float):
    from tac_msgs.msg import PmuFrame

    names, values, quality = list(real.channel_names), list(real.values), list(real.quality)
    n = len(names)
    for k, v in d.items():
        if k == "dup_channel":
            names[v % n] = names[(v + 1) % n]
        elif k == "quality_code":
            quality[v[0] % n] = v[1]
        elif k == "nan_quality":
            values[v[0] % n], quality[v[0] % n] = NAN, v[1]
        elif k == "value":
            values[v[0] % n] = v[1]
    if "values_len" in d:
        k = d["values_len"]
        values = values[:k] if k < 0 else values + [1.0] * k
    if "quality_len" in d:
        k = d["quality_len"]
        quality = quality[:k] if k < 0 else quality + [0] * k
    m = PmuFrame(frame_index=real.frame_index, channel_names=names, values=values,
                 quality=quality, repair_count=0, worst_latency_s=0.0)
    m.header.frame_id = FUZZ  # (its stamp: a copy of a real frame's, i.e. a duplicate)
    m.header.stamp.sec, m.header.stamp.nanosec = real.header.stamp.sec, real.header.stamp.nanosec
    if "stamp" in d:
        set_stamp(m, *d["stamp"], now)
    return m


@st.composite
def bad_event(draw, buses):
    kinds = ["kind", "event_id", "bus", "time", "order", "future", "stamp", "sequence"]
    chosen = draw(st.lists(st.sampled_from(kinds), min_size=1, max_size=3, unique=True))
    d = {"cleared": draw(st.booleans())}
    for k in chosen:
        if k == "kind":
            d[k] = draw(st.integers(2, 255))
        elif k == "event_id":
            d[k] = draw(st.one_of(st.just(0), st.integers(2**63, 2**64 - 1)))
        elif k == "bus":
            d[k] = draw(st.integers(-(2**31), 2**31 - 1).filter(lambda b: b not in buses))
        elif k == "time":
            d[k] = (draw(st.sampled_from(["fault_time_s", "clear_time_s"])), draw(NOT_TIME))
        elif k == "order":
            d[k] = draw(st.floats(0.0, 10.0))
        elif k == "future":
            d[k] = draw(st.floats(90.0, 9.0e4))
        elif k == "stamp":
            d[k] = draw(BAD_STAMP)
        elif k == "sequence":
            d[k] = draw(st.sampled_from(["replay", "older", "other_clearing", "cleared_twice"]))
    return d


def event_msg(d: dict, now: float, last_event: int):
    """A FaultEvent: well formed but for the defects in ``d``; the ``sequence`` defects need a
    decided fault (``last_event`` >= 1) and stand for a copy of it, an older one, a clearing of
    another fault and a second clearing."""
    from tac_msgs.msg import FaultEvent

    cleared = d["cleared"]
    m = FaultEvent(event_id=last_event + 1, kind=int(cleared), bus=8, fault_time_s=max(now - 0.1, 0),
                   clear_time_s=max(now - 0.05, 0.05))
    set_stamp(m, "now", 0, now)
    seq = d.get("sequence")
    if seq == "replay":
        m.kind, m.event_id = FaultEvent.KIND_APPLIED, last_event
    elif seq == "older":
        m.kind, m.event_id = FaultEvent.KIND_APPLIED, max(last_event - 1, 0)
    elif seq in ("other_clearing", "cleared_twice"):
        m.kind = FaultEvent.KIND_CLEARED
        m.event_id = last_event + 7 if seq == "other_clearing" else last_event
    if "kind" in d:
        m.kind = d["kind"]
    if "event_id" in d:
        m.event_id = d["event_id"]
    if "bus" in d:
        m.bus = d["bus"]
    if "order" in d:
        m.clear_time_s = max(m.fault_time_s - d["order"], 0.0)
    if "future" in d:
        m.fault_time_s, m.clear_time_s = now + d["future"], now + d["future"] + 0.05
    if "time" in d:
        setattr(m, *d["time"])
    if "stamp" in d:
        set_stamp(m, *d["stamp"], now)
    return m


def test_coordinator_drops_and_counts_malformed_frames_and_events(g):
    """Frames and events: every malformed one dropped and counted; replays of the decided
    fault's events (a copy of its APPLIED would reopen it), a clearing of another fault, a
    second clearing: dropped too; the next real fault is still decided."""
    from tac.runtime import topics

    coord, probe = g.coord, g.probe
    d1 = g.decide()
    assert g.spin_until(lambda: probe.frames, 5.0)
    buses = set(g.sim.case.network["buses"])

    @fuzz()
    @given(st.lists(bad_frame(), min_size=1, max_size=4))
    def frames(batch):
        real = probe.frames[-1]
        msgs = [frame_msg(real, d, now_of(coord)) for d in batch]
        expect_counted(probe, {coord: counted(coord)}, topics.FRAMES, len(msgs),
                       lambda: [probe.publish(topics.FRAMES, m) for m in msgs])
    frames()

    @fuzz()
    @given(st.lists(bad_event(buses), min_size=1, max_size=3))
    def events(batch):
        msgs = [event_msg(d, now_of(coord), d1.event_id) for d in batch]
        expect_counted(probe, {coord: counted(coord)}, topics.EVENTS, len(msgs),
                       lambda: [probe.publish(topics.EVENTS, m) for m in msgs])
    events()
    d2 = g.decide(bus=7)  # still decides on a real fault, with every DC
    assert d2.decision_id > d1.decision_id and d2.event_id > d1.event_id


# -- DcStatus -> plant and coordinator -----------------------------------------------------------
@st.composite
def bad_status(draw, dcs):
    i = draw(st.integers(0, len(dcs) - 1))
    kinds = ["dc_id", "q", "decision_id", "float", "stamp", "old"]
    chosen = draw(st.lists(st.sampled_from(kinds), min_size=1, max_size=3, unique=True))
    d = {}
    for k in chosen:
        if k == "dc_id":
            other = [x for x in dcs if x != dcs[i]]
            d[k] = draw(st.one_of(st.sampled_from(other), ODD_NAMES).filter(
                lambda s, me=dcs[i]: s != me))
        elif k == "q":
            d[k] = draw(NOT_Q)
        elif k == "decision_id":
            d[k] = draw(st.integers(2**63, 2**64 - 1))
        elif k == "float":
            d[k] = (draw(st.sampled_from(["p_osc_pu", "p_ref_pu", "command_latency_s"])),
                    draw(NOT_FINITE))
        elif k == "stamp":
            d[k] = draw(BAD_STAMP)
        elif k == "old":
            d[k] = draw(st.floats(0.5, 100.0))
    return i, d


def status_msg(dc: str, agent, d: dict, now: float):
    from tac_msgs.msg import DcStatus

    m = DcStatus(dc_id=dc, applied_q=agent.core.q, in_service=True,
                 decision_id=agent.core.decision_id)
    m.header.frame_id = dc
    set_stamp(m, "now", 0, now)
    for k, v in d.items():
        if k == "dc_id":
            m.dc_id = v
        elif k == "q":
            m.applied_q = v
        elif k == "decision_id":
            m.decision_id = v
        elif k == "float":
            setattr(m, *v)
    if "old" in d:
        set_stamp(m, "old", d["old"], now)
    if "stamp" in d:
        set_stamp(m, *d["stamp"], now)
    return m


def test_plant_and_coordinator_drop_and_count_malformed_statuses(g):
    """A DcStatus reaches the plant and the coordinator: each drops and counts every malformed
    one (another DC's id on a DC's topic included: it would switch that DC), and the plant
    keeps every DC's q."""
    from tac.runtime import topics

    sim, coord, probe = g.sim, g.coord, g.probe
    switched = len(sim.plant.plant.q_log)

    @fuzz()
    @given(st.lists(bad_status(g.dcs), min_size=1, max_size=4))
    def run(batch):
        for i, d in batch:
            dc = g.dcs[i]
            m, rel = status_msg(dc, g.agents[dc], d, now_of(coord)), topics.dc_status(dc)
            expect_counted(probe, {sim: counted(sim), coord: counted(coord)}, rel, 1,
                           lambda r=rel, mm=m: probe.publish(r, mm, readers=2))
    run()
    assert len(sim.plant.plant.q_log) == switched, sim.plant.plant.q_log[switched:]  # none switched


# -- InjectFault -> plant ------------------------------------------------------------------------
@st.composite
def bad_request(draw, buses, horizon):
    kinds = ["bus", "duration_s", "at_time_s", "impedance_pu", "late"]
    chosen = draw(st.lists(st.sampled_from(kinds), min_size=1, max_size=3, unique=True))
    d = {}
    for k in chosen:
        if k == "bus":
            d[k] = draw(st.integers(-(2**31), 2**31 - 1).filter(lambda b: b not in buses))
        elif k in ("duration_s", "at_time_s"):
            d[k] = draw(NOT_TIME)
        elif k == "impedance_pu":
            d[k] = draw(st.one_of(NOT_TIME, st.floats(1.01e6, 1e308)))
        elif k == "late":
            d["at_time_s"] = draw(st.floats(horizon, 1e308))
    return d


def test_plant_refuses_and_counts_malformed_fault_requests(g):
    from tac.runtime import topics
    from tac_msgs.srv import InjectFault

    sim, probe = g.sim, g.probe
    client = probe.node.create_client(InjectFault, probe.name(topics.INJECT_FAULT))
    assert g.spin_until(client.service_is_ready, 10.0)
    buses = set(sim.case.network["buses"])

    @fuzz()
    @given(st.lists(bad_request(buses, sim.params.horizon_s), min_size=1, max_size=3))
    def run(batch):
        before, named = counted(sim), probe.drops_named(sim, topics.INJECT_FAULT)
        for d in batch:
            req = InjectFault.Request(bus=8, duration_s=0.0, at_time_s=0.0, impedance_pu=0.0)
            for k, v in d.items():
                setattr(req, k, v)
            fut = client.call_async(req)
            assert g.spin_until(fut.done, 10.0)
            res = fut.result()
            assert not res.accepted, (d, res.message)
        n = len(batch)
        assert g.spin_until(lambda: probe.drops_named(sim, topics.INJECT_FAULT) >= named + n, 10.0)
        assert counted(sim) == before + n
    run()
    t = sim.plant.t
    assert g.spin_until(lambda: sim.plant.t > t + 0.5, 10.0), "the plant stopped stepping"
    assert not sim.done


# -- SwitchCommand -> agents ---------------------------------------------------------------------
@st.composite
def bad_command(draw, dcs):
    i = draw(st.integers(0, len(dcs) - 1))
    how = draw(st.sampled_from(["unsigned", "foreign_key", "garbage_signature", "signed",
                                "replay"]))
    # a signed command's decision id is never fuzzed: it is kept older than the agent's last
    kinds = ["dc_id", "q", "stamp", "window"] + ([] if how == "signed" else ["decision_id"])
    chosen = draw(st.lists(st.sampled_from(kinds), min_size=0 if how == "replay" else 1,
                           max_size=3, unique=True))
    d = {"how": how}
    for k in chosen:
        if k == "dc_id":
            d[k] = draw(ODD_NAMES.filter(lambda s, me=dcs[i]: s != me))
        elif k == "q":
            d[k] = draw(NOT_Q)
        elif k == "stamp":
            d[k] = draw(BAD_STAMP)
        elif k == "window":
            d[k] = draw(st.one_of(st.floats(-1e4, -3.0), st.floats(3.0, 1e4)))
        elif k == "decision_id":
            d[k] = draw(U64)
    if how == "garbage_signature":
        d["signature"] = draw(st.binary(min_size=1, max_size=100))
    return i, d


def command_msg(dc: str, agent, d: dict, now: float, signer, replays: list):
    from tac.runtime.auth import Signer
    from tac_msgs.msg import SwitchCommand
    from tac_ros.security import sign_command

    if d["how"] == "replay" and replays:
        src = replays[-1]
        m = SwitchCommand(decision_id=src.decision_id, dc_id=src.dc_id, q=src.q,
                          key_id=src.key_id, signature=list(src.signature))
        m.header.frame_id = src.header.frame_id
        m.header.stamp.sec, m.header.stamp.nanosec = src.header.stamp.sec, src.header.stamp.nanosec
        return m
    last = agent.core.decision_id
    # signed: an older decision than the agent's last, so that no defect can be "valid"
    m = SwitchCommand(decision_id=max(last - 1, 0), dc_id=dc, q=1.0)
    m.header.frame_id = FUZZ
    set_stamp(m, "now", 0, now)
    for k, v in d.items():
        if k == "dc_id":
            m.dc_id = v
        elif k == "q":
            m.q = v
        elif k == "decision_id":
            m.decision_id = v
    if "window" in d:
        set_stamp(m, "ahead" if d["window"] > 0 else "old", abs(d["window"]), now)
    if "stamp" in d:
        set_stamp(m, *d["stamp"], now)
    if d["how"] in ("signed", "replay"):
        sign_command(signer, m)
    elif d["how"] == "foreign_key":
        sign_command(Signer.generate(), m)
    elif d["how"] == "garbage_signature":
        m.key_id, m.signature = signer.key_id, list(d["signature"])
    return m


def test_agents_drop_or_refuse_every_malformed_or_forged_command(g):
    """Commands: malformed ones dropped, unsigned / forged / foreign / replayed / stale /
    future ones refused, even signed with the coordinator's own key; every one counted; the
    agents and the plant still follow the next real decision."""
    from tac.runtime import topics

    probe, signer = g.probe, g.coord.signer
    if not all(a.core.decision_id > 0 for a in g.agents.values()):
        g.decide()  # a decision to replay and to be older than
    assert all(probe.commands[dc] for dc in g.dcs)
    q_before = {dc: a.core.q for dc, a in g.agents.items()}

    @fuzz()
    @given(st.lists(bad_command(g.dcs), min_size=1, max_size=4))
    def run(batch):
        for i, d in batch:
            dc = g.dcs[i]
            agent = g.agents[dc]
            m, rel = command_msg(dc, agent, d, now_of(agent), signer, probe.commands[dc]), \
                topics.q_cmd(dc)
            expect_counted(probe, {agent: counted(agent)}, rel, 1,
                           lambda r=rel, mm=m: probe.publish(r, mm, readers=2))
    run()
    assert {dc: a.core.q for dc, a in g.agents.items()} == q_before
    d = g.decide(bus=9)  # alive: the next real decision is applied by every agent and the plant
    assert d.decision_id > 1


# -- the lockstep barrier's topics (ticks, acks) and the data topics under lockstep --------------
@st.composite
def bad_tick(draw):
    how = draw(st.sampled_from(["foreign", "no_run", "t", "jump"]))
    return (how, draw(U64), draw(U64), draw(st.floats(allow_nan=True)),
            draw(st.one_of(NOT_TIME, st.floats(2.0**31, 1e308))), draw(st.floats(61.0, 2.0e9)),
            draw(U64), draw(U64))


def tick_msg(spec, real):
    """A LockstepTick that no peer may take: another run's, no run id, a time that is no sim
    time (of the real run), or a jump far ahead of the run's tick."""
    from tac_msgs.msg import LockstepTick

    how, run_id, seq, t_any, t_bad, jump, samples, events = spec
    m = LockstepTick(run_id=run_id, seq=seq, t_s=t_any, samples_total=samples,
                     events_total=events)
    if how == "foreign":
        m.run_id = run_id if run_id not in (0, real.run_id) else real.run_id ^ 0x5A5A
    elif how == "no_run":
        m.run_id = 0
    elif how == "t":
        m.run_id, m.t_s = real.run_id, t_bad
    else:  # the real run, its next tick, far in the future
        m.run_id, m.seq, m.t_s = real.run_id, real.seq + 1, real.t + jump
        m.samples_total, m.events_total = real.samples, real.events
    return m


@st.composite
def bad_ack(draw, dcs):
    how = draw(st.sampled_from(["role", "agent_no_dc", "agent_unknown_dc", "dc_on_role",
                                "foreign", "t", "next_due", "unsent"]))
    return (how, draw(st.integers(0, 255).filter(lambda r: r not in (1, 2, 3))),
            draw(ODD_NAMES.filter(lambda s: s not in dcs and s)), draw(st.sampled_from([1, 2, 3])),
            draw(st.one_of(NOT_TIME, st.floats(2.0**31, 1e308))), draw(U64), draw(U64))


def ack_msg(spec, barrier, dcs):
    from tac_msgs.msg import LockstepAck

    how, code, name, role, t_bad, run_id, counts = spec
    tick = barrier.tick
    m = LockstepAck(role=role, dc_id=dcs[0] if role == 3 else "", run_id=barrier.run_id,
                    tick_seq=tick.seq, t_s=tick.t, samples_received=counts,
                    frames_received=counts, commands_received=counts, next_due_s=INF)
    if how == "role":
        m.role = code
    elif how == "agent_no_dc":
        m.role, m.dc_id = 3, ""
    elif how == "agent_unknown_dc":
        m.role, m.dc_id = 3, name
    elif how == "dc_on_role":
        m.role, m.dc_id = (1 if role == 3 else role), dcs[-1]
    elif how == "foreign":
        m.run_id = run_id if run_id != barrier.run_id else run_id ^ 1
    elif how == "t":
        m.t_s = t_bad
    elif how == "next_due":
        m.next_due_s = NAN
    else:  # (not as the supervisor: the coordinator would follow it, see the report)
        m.role, m.dc_id = (2, "") if role != 3 else (3, dcs[0])
        m.tick_seq = tick.seq + 10**6 + (counts % 10**6)
    return m


def test_lockstep_peers_and_plant_drop_and_count_malformed_ticks_acks_and_data(tac_graph):
    """A graph in lockstep (its own namespace): malformed or foreign ticks are dropped and
    counted by every peer, malformed acks by the plant; malformed samples, frames, events and
    commands under lockstep too; the barrier drops no peer and the event is still decided and
    applied."""
    ls = {"lockstep": True}
    graph = tac_graph("kundur", namespace="/fuzz_ls", extra={
        "grid_sim": {**ls, "fault_bus": 0, "horizon_s": 600.0, "real_time_factor": 1.0,
                     "wait_for_graph_s": 60.0},
        "supervisor": ls, "coordinator": ls, "ibr_agent": ls})
    f = Fuzzed(graph.harness, graph.nodes, "/fuzz_ls", "fuzz_probe_ls")
    f.report_every_refusal()
    module_signers = dict(SIGNERS)
    SIGNERS.update(f.signers())  # this graph's ring, for this test
    try:
        _fuzz_lockstep(f)
    finally:
        SIGNERS.clear()
        SIGNERS.update(module_signers)


def _fuzz_lockstep(f) -> None:
    from tac.runtime import topics
    from tac_ros import qos

    sim, probe = f.sim, f.probe
    assert f.spin_until(lambda: sim.started and sim.plant.t > 0.5, 90.0), "no start"
    peers = [f.sup, f.coord, *f.agents.values()]
    barrier = sim.lockstep.barrier
    keep_all = qos.LOCKSTEP

    @fuzz(EXAMPLES // 2)
    @given(st.lists(bad_tick(), min_size=1, max_size=3))
    def ticks(batch):
        before = {p: p.lockstep.rejected for p in peers}
        msgs = [tick_msg(s, barrier.tick) for s in batch]
        expect_counted(probe, {p: counted(p) for p in peers}, topics.LOCKSTEP_TICK, len(msgs),
                       lambda: [probe.publish(topics.LOCKSTEP_TICK, m, len(peers), keep_all)
                                for m in msgs])
        assert all(p.lockstep.rejected == before[p] + len(msgs) for p in peers)
    ticks()

    @fuzz(EXAMPLES // 2)
    @given(st.lists(bad_ack(f.dcs), min_size=1, max_size=3))
    def acks(batch):
        before = sim.lockstep.rejected
        msgs = [ack_msg(s, barrier, f.dcs) for s in batch]
        # the coordinator reads the supervisor's acks too (and counts the bad ones it takes)
        expect_counted(probe, {sim: counted(sim)}, topics.LOCKSTEP_ACK, len(msgs),
                       lambda: [probe.publish(topics.LOCKSTEP_ACK, m, 2, keep_all)
                                for m in msgs])
        assert sim.lockstep.rejected == before + len(msgs)
    acks()

    pmus = _pmu_cases(f.sup)

    buses = set(sim.case.network["buses"])
    unsigned = ("unsigned", "foreign_key", "garbage_signature")  # nothing accepted yet to be older than

    @fuzz(EXAMPLES // 3)
    @given(st.lists(bad_sample(pmus, batch=True), min_size=1, max_size=3),
           st.lists(bad_frame(), max_size=2),
           st.lists(bad_event(buses), max_size=2),
           st.lists(bad_command(f.dcs).filter(lambda c: c[1]["how"] in unsigned), max_size=2))
    def data(samples, frames, events, commands):
        sup, coord = f.sup, f.coord
        m = batch_msg([sample_msg(pmus[i], d, now_of(sup)) for i, d in samples], now_of(sup))
        expect_counted(probe, {sup: counted(sup)}, topics.PMU_BATCH, len(samples),
                       lambda: probe.publish(topics.PMU_BATCH, m, profile=keep_all))
        if frames and probe.frames:  # dropped when the coordinator handles the next tick
            msgs = [frame_msg(probe.frames[-1], d, now_of(coord)) for d in frames]
            expect_counted(probe, {coord: counted(coord)}, topics.FRAMES, len(msgs),
                           lambda: [probe.publish(topics.FRAMES, m) for m in msgs])
        if events:
            msgs = [event_msg(d, now_of(coord), 0) for d in events]
            expect_counted(probe, {coord: counted(coord)}, topics.EVENTS, len(msgs),
                           lambda: [probe.publish(topics.EVENTS, m) for m in msgs])
        for i, d in commands:
            dc = f.dcs[i]
            agent = f.agents[dc]
            m, rel = command_msg(dc, agent, d, now_of(agent), f.coord.signer, []), topics.q_cmd(dc)
            expect_counted(probe, {agent: counted(agent)}, rel, 1,
                           lambda r=rel, mm=m: probe.publish(r, mm, readers=2))
    data()
    assert not sim.lockstep.dropped, sim.lockstep.summary()
    f.decide()  # the barrier still steps, the event is decided and applied in lockstep
    assert not sim.lockstep.dropped, sim.lockstep.summary()
