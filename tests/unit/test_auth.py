"""Authenticated commands (tac.runtime.auth): signing and verification of plain values, the
agent's verifier (unsigned, forged, altered, wrong key, replayed, stale / future), key files."""

from __future__ import annotations

import os

import pytest

from tac.errors import ConfigError
from tac.runtime.agent import AgentCore, Command
from tac.runtime.auth import (
    NS,
    CommandVerifier,
    KeyFileError,
    Signer,
    check_keypair,
    command_bytes,
    decision_bytes,
    ephemeral_keyring,
    load_public_key,
    load_signer,
    verify_decision,
    write_keypair,
)

T = 10 * NS  # the command's stamp: sim t = 10 s


@pytest.fixture(scope="module")
def signer():
    return Signer.generate()


def _cmd(signer, decision=1, q=1.0, stamp=T, dc="dc63"):
    """The fields of a signed command, as the agent gets them."""
    return {"dc_id": dc, "decision_id": decision, "q": q, "stamp": stamp,
            "key_id": signer.key_id, "signature": signer.sign_command(decision, dc, q, stamp)}


def _check(v, c, now=T):
    return v.check(**c, now=now)


def test_a_signed_command_is_accepted_and_the_key_names_itself(signer):
    v = CommandVerifier(signer.public_key)
    assert v.key_id == signer.key_id and len(signer.key_id) == 16
    assert _check(v, _cmd(signer)) is None
    assert (v.accepted, v.rejected) == (1, 0)


def test_unsigned_forged_and_altered_commands_are_refused(signer):
    v = CommandVerifier(signer.public_key)
    c = _cmd(signer)
    assert "unsigned" in _check(v, {**c, "signature": b""})
    assert "bad signature" in _check(v, {**c, "signature": bytes(64)})  # forged
    assert "bad signature" in _check(v, {**c, "signature": b"\x01" * 7})  # not even 64 bytes
    assert "bad signature" in _check(v, {**c, "q": 0.0})  # altered q
    assert "bad signature" in _check(v, {**c, "decision_id": 2})  # altered decision id
    assert "bad signature" in _check(v, {**c, "dc_id": "dc79"})  # sent to another DC
    assert "bad signature" in _check(v, {**c, "stamp": T + 1})  # altered stamp
    assert (v.accepted, v.rejected) == (0, 7)
    assert _check(v, c) is None  # nothing refused moved the state on


def test_another_key_is_refused_by_its_id_or_its_signature(signer):
    v = CommandVerifier(signer.public_key)
    other = Signer.generate()
    why = _check(v, _cmd(other))
    assert "wrong key id" in why and other.key_id in why and signer.key_id in why
    # a forger claiming the right key id still lacks the key
    assert "bad signature" in _check(v, {**_cmd(other), "key_id": signer.key_id})


def test_decision_ids_only_move_forward_and_a_resend_is_a_retransmission(signer):
    v = CommandVerifier(signer.public_key)
    first = _cmd(signer, decision=3, q=1.0, stamp=T)
    assert _check(v, first) is None
    assert "replayed" in _check(v, first, now=T + NS // 2)  # the same bytes again
    why = _check(v, _cmd(signer, decision=2, q=0.0, stamp=T + NS // 4), now=T + NS // 2)
    assert "replayed" in why and "older than the last accepted decision 3" in why
    # the coordinator's resend: same decision and q, fresh stamp (tac.runtime.confirm)
    assert _check(v, _cmd(signer, decision=3, q=1.0, stamp=T + NS), now=T + NS) is None
    assert v.retransmissions == 1
    assert "replayed" in _check(v, first, now=T + NS)  # the older original, after the resend
    why = _check(v, _cmd(signer, decision=3, q=0.0, stamp=T + 2 * NS), now=T + 2 * NS)
    assert "conflicting" in why
    assert _check(v, _cmd(signer, decision=4, q=0.0, stamp=T + 2 * NS), now=T + 2 * NS) is None


def test_the_order_is_kept_per_dc(signer):
    v = CommandVerifier(signer.public_key)
    assert _check(v, _cmd(signer, decision=5, dc="dc63")) is None
    assert _check(v, _cmd(signer, decision=2, dc="dc79")) is None  # another DC's state


def test_stale_and_future_stamps_fall_outside_the_window(signer):
    v = CommandVerifier(signer.public_key, window_s=2.0)
    c = _cmd(signer)
    why = _check(v, c, now=T + int(2.5 * NS))
    assert why.startswith("stale stamp") and "2.500 s before" in why and "window 2 s" in why
    assert _check(v, c, now=T - int(2.5 * NS)).startswith("future stamp")
    assert _check(v, c, now=T + 2 * NS) is None  # on the edge: accepted
    wall = _cmd(signer, stamp=1_700_000_000 * NS)  # a coordinator on wall time
    assert "clock mismatch" in _check(v, wall, now=T)
    with pytest.raises(ConfigError, match="window"):
        CommandVerifier(signer.public_key, window_s=0.0)


def test_canonical_bytes_are_fixed_and_tagged(signer):
    a = command_bytes("k", 1, "dc63", 1.0, 5)
    assert a == command_bytes("k", 1, "dc63", 1.0, 5)
    assert a.startswith(b"TAC1/SwitchCommand\0")
    assert command_bytes("k", 1, "dc6", 31.0, 5) != command_bytes("k", 1, "dc63", 1.0, 5)
    d = decision_bytes("k", 1, 2, ["dc63", "dc79"], [1.0, 0.0], 5)
    assert d.startswith(b"TAC1/CoordinationDecision\0")
    with pytest.raises(ValueError):
        decision_bytes("k", 1, 2, ["dc63"], [1.0, 0.0], 5)


def test_a_decision_is_signed_over_its_q_vector_dcs_and_event(signer):
    dcs, q = ["dc63", "dc79"], [1.0, 0.0]
    sig = signer.sign_decision(4, 2, dcs, q, T)
    pk = signer.public_key
    assert verify_decision(pk, signer.key_id, sig, 4, 2, dcs, q, T) is None
    assert "bad signature" in verify_decision(pk, signer.key_id, sig, 4, 2, dcs, [0.0, 0.0], T)
    assert "bad signature" in verify_decision(pk, signer.key_id, sig, 4, 3, dcs, q, T)
    assert "bad signature" in verify_decision(pk, signer.key_id, sig, 4, 2, dcs[::-1], q, T)
    assert "unsigned" in verify_decision(pk, signer.key_id, b"", 4, 2, dcs, q, T)
    # a command's signature never passes for a decision's
    one = signer.sign_command(4, "dc63", 1.0, T)
    assert verify_decision(pk, signer.key_id, one, 4, 2, ["dc63"], [1.0], T) is not None


def test_the_agent_core_queues_only_what_its_verifier_accepts(signer):
    from tac.latency import Latency

    core = AgentCore("dc63", Latency(), verifier=CommandVerifier(signer.public_key))
    ok = _cmd(signer, decision=1, q=1.0)
    ok["stamp_ns"] = ok.pop("stamp")
    assert "bad signature" in core.authenticate(**{**ok, "q": 0.0}, now_ns=T)
    assert core.authenticate(**ok, now_ns=T) is None
    assert core.command(Command(1, 1.0, 10.0), 10.0)
    assert AgentCore("dc63", Latency()).authenticate(**{**ok, "signature": b""}, now_ns=T) is None


# -- key files ---------------------------------------------------------------------------------
def test_key_pair_files_round_trip_with_private_mode_0600(tmp_path):
    kp = write_keypair(tmp_path / "k")
    assert oct(kp.private.stat().st_mode & 0o777) == "0o600"
    s = load_signer(kp.private)
    assert s.key_id == kp.key_id == check_keypair(kp.private, kp.public)
    v = CommandVerifier.from_file(kp.public)
    assert _check(v, _cmd(s)) is None
    with pytest.raises(KeyFileError, match="exists; give --force"):
        write_keypair(tmp_path / "k")
    again = write_keypair(tmp_path / "k", force=True)
    assert again.key_id != kp.key_id and oct(again.private.stat().st_mode & 0o777) == "0o600"


def test_ephemeral_key_pair_lives_in_a_private_temp_folder():
    ring = ephemeral_keyring(["coordinator", "dc6"])
    assert oct(ring.dir.stat().st_mode & 0o777) == "0o700"
    assert load_signer(ring.private("dc6")).key_id == ring.key_ids["dc6"]


def test_bad_key_files_name_the_file_and_the_reason(tmp_path):
    kp = write_keypair(tmp_path / "k")
    missing = tmp_path / "nope.key"
    with pytest.raises(KeyFileError) as err:
        load_signer(missing)
    assert str(missing) in str(err.value) and "missing" in str(err.value)
    with pytest.raises(KeyFileError, match="missing"):
        load_public_key(tmp_path / "nope.pub")
    os.chmod(kp.private, 0o644)
    with pytest.raises(KeyFileError) as err:
        load_signer(kp.private)
    assert str(kp.private) in str(err.value) and "0644" in str(err.value) \
        and "chmod 600" in str(err.value)
    os.chmod(kp.private, 0o600)
    with pytest.raises(KeyFileError, match="not a PEM private key"):
        load_signer(_private(tmp_path, "junk.key", b"hello"))
    # the public one given: named first, before its mode
    with pytest.raises(KeyFileError, match="is a public key; signing_key takes the private"):
        load_signer(kp.public)
    with pytest.raises(KeyFileError, match="not a PEM public key"):
        load_public_key(kp.private)
    with pytest.raises(KeyFileError, match="not Ed25519"):
        load_signer(_private(tmp_path, "ec.key", _ec_pem()))
    with pytest.raises(KeyFileError, match="not a regular file"):
        load_public_key(tmp_path)
    other = write_keypair(tmp_path / "other")
    with pytest.raises(KeyFileError, match="does not belong"):
        check_keypair(kp.private, other.public)


def _private(folder, name, data: bytes):
    p = folder / name
    p.write_bytes(data)
    os.chmod(p, 0o600)
    return p


def _ec_pem() -> bytes:
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric import ec

    return ec.generate_private_key(ec.SECP256R1()).private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption())


def test_bench_auth_times_every_step():
    from tac.runtime.commands import bench_auth

    r = bench_auth(n=50, n_dc=3)
    for k in ("sign", "ed25519_verify", "agent_check", "decision_sign_all"):
        assert 0 < r[k]["p50_us"] < 1e5, (k, r[k])
