"""Signed statuses, events, frames and batches (tac.runtime.auth.MessageVerifier): every field is
signed (a hypothesis fuzz alters each one after signing: refused as a bad signature), and an
unsigned, foreign-key, other-sender, stale, future or replayed message is refused with its
reason; a status repeated byte for byte is skipped quietly, an event repeated is a replay."""

from __future__ import annotations

import copy
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tac.runtime import auth
from tac.runtime.auth import NS, MessageVerifier, Signer, sign_message
from tac.runtime.commands import sample_messages

KINDS = {"PmuBatch": auth.PMU_BATCH, "PmuFrame": auth.PMU_FRAME, "DcStatus": auth.DC_STATUS,
         "FaultEvent": auth.FAULT_EVENT}
CASE, PMUS, MSGS = sample_messages("kundur", 3)
SENDER = {"PmuBatch": "plant", "PmuFrame": "supervisor", "DcStatus": CASE.dc_ids[0],
          "FaultEvent": "plant"}
T = 10 * NS  # the messages' stamp (sample_messages: sec=0; set here to 10 s)


@pytest.fixture(scope="module")
def keys():
    return {n: Signer.generate() for n in auth.ring_names(CASE.dc_ids)}


def _signed(keys, name: str, stamp_s: int = 10, by: str | None = None):
    m = copy.deepcopy(MSGS[name])
    m.header.stamp.sec = stamp_s
    return sign_message(keys[by or SENDER[name]], KINDS[name], m)


def _verifier(keys, name: str) -> MessageVerifier:
    return MessageVerifier(KINDS[name], {n: k.public_key for n, k in keys.items()}, 2.0)


@pytest.mark.parametrize("name", list(KINDS))
def test_a_signed_message_is_taken_and_each_kind_of_forgery_refused(keys, name):
    v = _verifier(keys, name)
    sender = SENDER[name]
    m = _signed(keys, name)
    assert len(m.signature) == 64 and m.key_id == keys[sender].key_id
    assert v.check(sender, m, T) is None
    unsigned = copy.deepcopy(m)
    unsigned.signature, unsigned.key_id = b"", ""
    assert v.check(sender, unsigned, T + 1).startswith(f"unsigned {name}")
    foreign = sign_message(Signer.generate(), KINDS[name], copy.deepcopy(m))
    assert v.check(sender, foreign, T + 1).startswith("wrong key id")
    claimed = copy.deepcopy(foreign)
    claimed.key_id = m.key_id  # the right key id, the wrong key
    assert v.check(sender, claimed, T + 1).startswith("bad signature")
    # signed by another node of the graph: not this sender's (an agent's key on another DC)
    other = "dc9" if sender != "dc9" else "dc6"
    assert v.check(sender, _signed(keys, name, by=other), T + 1).startswith("wrong key id")
    assert v.check(sender, _signed(keys, name, 5), 10 * NS).startswith("stale stamp")
    assert v.check(sender, _signed(keys, name, 15), 10 * NS).startswith("future stamp")
    assert v.check(sender, _signed(keys, name, 11), 11 * NS) is None
    assert v.check(sender, m, 11 * NS).startswith("replayed")  # older than the last taken
    again = v.check(sender, _signed(keys, name, 11), 11 * NS)
    assert again == (auth.DUPLICATE if name == "DcStatus" else again)
    if name != "DcStatus":
        assert again.startswith("replayed: a copy")
    assert v.accepted == 2 and v.rejected + v.duplicates == 8
    broken = copy.deepcopy(m)
    broken.header.frame_id = 3  # not a string: refused, never raised
    assert v.check(sender, broken, T).startswith("bad signature")


def _fields(name):
    return [path for path, _ in KINDS[name].fields] + ["header.stamp.nanosec"]


def _set(msg, path: str, value):
    *parents, last = path.split(".")
    for p in parents:
        msg = getattr(msg, p)
    setattr(msg, last, value)


def _altered(old, draw):
    """Another value of the same type as ``old``."""
    if isinstance(old, bool):
        return not old
    if isinstance(old, int):
        return old ^ draw(st.sampled_from([1, 2, 4, 8, 64]))  # (within the field's type)
    if isinstance(old, float):
        new = draw(st.floats(allow_nan=False).filter(lambda x: x != old))
        return new
    if isinstance(old, str):
        return old + draw(st.text(min_size=1, max_size=3))
    seq = list(old)
    if not seq:
        return [1]
    i = draw(st.integers(0, len(seq) - 1))
    x = seq[i]
    if isinstance(x, str):
        seq[i] = x + "x"
    elif isinstance(x, float):
        seq[i] = x + 1.0 if math.isfinite(x) else 0.0
    else:
        seq[i] = x ^ 1
    return type(old)(old.typecode, seq) if hasattr(old, "typecode") else seq


@settings(max_examples=150, deadline=None, derandomize=True, database=None)
@given(st.data())
def test_every_signed_field_is_covered(keys, data):
    """Alter any one field of a genuine message after signing: refused as a bad signature."""
    name = data.draw(st.sampled_from(list(KINDS)))
    path = data.draw(st.sampled_from(_fields(name)))
    m = _signed(keys, name)
    obj = m
    for p in path.split("."):
        obj = getattr(obj, p)
    _set(m, path, _altered(obj, data.draw))
    v = _verifier(keys, name)
    assert v.check(SENDER[name], m, T).startswith("bad signature"), (name, path)
