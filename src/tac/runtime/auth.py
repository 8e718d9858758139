"""Authenticated messages: every message that actuates a DC or triggers a decision is signed by
its sender's Ed25519 key and checked by each node that acts on it (docs/DESIGN.md,
"Authenticated messages"). ROS-free: plain values in, a reason string out; the nodes only wire
it (tac_ros.security). The coordinator signs every SwitchCommand and CoordinationDecision (an
agent checks each command: :class:`CommandVerifier`); each agent signs its DcStatus with a key
of its own, the plant its FaultEvents and PmuBatches, the supervisor its PmuFrames
(:class:`SignedKind`, :func:`sign_message`; the receivers check them: :class:`MessageVerifier`).
A graph has a key ring, one pair per node (:class:`KeyRing`: ``<name>.key`` and ``<name>.pub``,
the names :func:`ring_names`).

Why: DDS-Security (SROS2) is not available with the Jazzy wheels (the fastrtps wheel is built
without its security plugins), so any process on the domain can publish on any topic. The
signature is checked in our own messages instead. Library: ``cryptography`` (PyCA), Ed25519
from its hazmat primitives, backed by OpenSSL.

**Canonical bytes.** A signature covers a fixed, length-prefixed big-endian encoding (never a
ROS serialisation, so it does not depend on the middleware), starting with a domain tag so that
one kind's signature can never pass as another's:

* command: ``b"TAC1/SwitchCommand\\0"``, key id, decision id (u64), dc id, q (IEEE float64),
  stamp (i64 nanoseconds: ``header.stamp.sec * 1e9 + header.stamp.nanosec``, exactly as sent);
* decision: ``b"TAC1/CoordinationDecision\\0"``, key id, decision id (u64), event id (u64), the
  number of DCs (u32) then each dc id, then each q (float64), stamp (i64 ns);
* a status, an event, a frame, a batch: ``b"TAC1/<type>\\0"``, key id, every field of
  :class:`SignedKind`'s list in order, stamp (i64 ns).

Strings are UTF-8 behind a u32 length, arrays behind their u32 length. The key id is the first
8 bytes (16 hex digits) of the SHA-256 of the raw 32-byte public key, so a key pair names
itself.

**What an agent accepts** (:class:`CommandVerifier`, one state per DC), in this order; each
refusal returns its reason:

1. a signature (``unsigned`` otherwise);
2. the key id of the public key it holds (``wrong key id``);
3. a valid signature over the command's content (``bad signature``: forged, or altered after
   signing, e.g. another q or decision id);
4. a stamp within ``window_s`` (sim s, both ways) of the agent's clock (``stale`` / ``future``);
5. order: a decision id above the last accepted one for that DC, or **a retransmission**: the
   same decision id and q as the last accepted command with a strictly newer stamp. The
   coordinator resends an unconfirmed command with the same decision id and a fresh stamp
   (tac.runtime.confirm), so this is what a resend looks like. Refused: an older decision id
   (``replayed``), the same decision id with another q (``conflicting``: two different signed
   commands for one decision), the same decision id with the same or an older stamp
   (``replayed``: a byte-for-byte copy of a command already accepted; our coordinator never sends
   one, every send is stamped anew).

Not covered: confidentiality (everything travels in clear), the per-PMU topics, /clock and the
lockstep barrier (not signed), key revocation, a compromised node holding a real key, a
receiver restarted (it starts with no state: a genuine message younger than the window can be
replayed to it once).
"""

from __future__ import annotations

import atexit
import hashlib
import math
import os
import shutil
import stat
import struct
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from tac.errors import ConfigError
from tac.runtime.clock import NS

DEFAULT_WINDOW_S = 2.0  #: sim s a command's stamp may be off the agent's clock, either way
_CMD_TAG = b"TAC1/SwitchCommand\0"
_DECISION_TAG = b"TAC1/CoordinationDecision\0"


class KeyFileError(ConfigError):
    """A key file is missing, too open, or not an Ed25519 key in PEM (names the file and why)."""


# -- canonical bytes ---------------------------------------------------------------------------
def _str(s: str) -> bytes:
    b = s.encode("utf-8")
    return struct.pack(">I", len(b)) + b


def stamp_ns(sec: int, nanosec: int) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds (what is signed)."""
    return int(sec) * NS + int(nanosec)


def command_bytes(key_id: str, decision_id: int, dc_id: str, q: float, stamp: int) -> bytes:
    """What a SwitchCommand's signature covers (``stamp`` in ns)."""
    return b"".join([_CMD_TAG, _str(key_id), struct.pack(">Q", int(decision_id)), _str(dc_id),
                     struct.pack(">d", float(q)), struct.pack(">q", int(stamp))])


def decision_bytes(key_id: str, decision_id: int, event_id: int, dc_ids: Sequence[str],
                   q: Sequence[float], stamp: int) -> bytes:
    """What a CoordinationDecision's signature covers (``stamp`` in ns)."""
    if len(dc_ids) != len(q):
        raise ValueError(f"{len(q)} q values for {len(dc_ids)} DCs")
    parts = [_DECISION_TAG, _str(key_id), struct.pack(">QQI", int(decision_id), int(event_id),
                                                      len(dc_ids))]
    parts += [_str(d) for d in dc_ids]
    parts += [struct.pack(f">{len(q)}d", *(float(v) for v in q)), struct.pack(">q", int(stamp))]
    return b"".join(parts)


# -- keys --------------------------------------------------------------------------------------
def _crypto():
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric import ed25519

    return serialization, ed25519


def key_id_of(public_key) -> str:
    """16 hex digits naming an Ed25519 public key (SHA-256 of its raw bytes)."""
    serialization, _ = _crypto()
    raw = public_key.public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)
    return hashlib.sha256(raw).hexdigest()[:16]


def _read(path: Path, what: str) -> bytes:
    if not path.exists():
        raise KeyFileError(f"{what} {path}: missing (make a key pair with `tac keys init --out "
                           "DIR`, or `keys: auto` in the graph file)")
    if not path.is_file():
        raise KeyFileError(f"{what} {path}: not a regular file")
    try:
        return path.read_bytes()
    except OSError as exc:
        raise KeyFileError(f"{what} {path}: cannot be read: {exc.strerror}") from None


class Signer:
    """The coordinator's side: an Ed25519 private key and its key id."""

    def __init__(self, private_key) -> None:
        self.key = private_key
        self.public_key = private_key.public_key()
        self.key_id = key_id_of(self.public_key)

    @classmethod
    def generate(cls) -> Signer:
        _, ed25519 = _crypto()
        return cls(ed25519.Ed25519PrivateKey.generate())

    def sign_command(self, decision_id: int, dc_id: str, q: float, stamp: int) -> bytes:
        return self.key.sign(command_bytes(self.key_id, decision_id, dc_id, q, stamp))

    def sign_decision(self, decision_id: int, event_id: int, dc_ids: Sequence[str],
                      q: Sequence[float], stamp: int) -> bytes:
        return self.key.sign(decision_bytes(self.key_id, decision_id, event_id, dc_ids, q, stamp))


def load_signer(path: str | Path) -> Signer:
    """The coordinator's private key (PEM, PKCS#8, unencrypted). Refused: a missing file, one
    that group or others may read or write (chmod 600), anything but an Ed25519 private key."""
    from cryptography.exceptions import UnsupportedAlgorithm

    serialization, ed25519 = _crypto()
    path = Path(path)
    what = "private key file"
    data = _read(path, what)
    if b"-----BEGIN PUBLIC KEY-----" in data:
        raise KeyFileError(f"{what} {path}: is a public key; signing_key takes the private key "
                           f"(the .key file beside it, not the .pub)")
    mode = stat.S_IMODE(path.stat().st_mode)
    if mode & 0o077:
        raise KeyFileError(f"{what} {path}: mode {mode:04o} lets group/others at it: run "
                           f"`chmod 600 {path}`")
    try:
        key = serialization.load_pem_private_key(data, password=None)
    except TypeError:
        raise KeyFileError(f"{what} {path}: encrypted keys are not supported (the node starts "
                           "unattended)") from None
    except (ValueError, UnsupportedAlgorithm) as exc:
        raise KeyFileError(f"{what} {path}: not a PEM private key ({exc.__class__.__name__}: "
                           f"{str(exc).splitlines()[0] if str(exc) else 'unreadable'})") from None
    if not isinstance(key, ed25519.Ed25519PrivateKey):
        raise KeyFileError(f"{what} {path}: a {type(key).__name__.removeprefix('_')} key, not "
                           "Ed25519")
    return Signer(key)


def load_public_key(path: str | Path):
    """The coordinator's public key (PEM, SubjectPublicKeyInfo), as agents hold it."""
    from cryptography.exceptions import UnsupportedAlgorithm

    serialization, ed25519 = _crypto()
    path = Path(path)
    what = "public key file"
    data = _read(path, what)
    try:
        key = serialization.load_pem_public_key(data)
    except (ValueError, UnsupportedAlgorithm) as exc:
        raise KeyFileError(f"{what} {path}: not a PEM public key ({exc.__class__.__name__}: "
                           f"{str(exc).splitlines()[0] if str(exc) else 'unreadable'})") from None
    if not isinstance(key, ed25519.Ed25519PublicKey):
        raise KeyFileError(f"{what} {path}: a {type(key).__name__.removeprefix('_')} key, not "
                           "Ed25519")
    return key


@dataclass(frozen=True)
class KeyPair:
    private: Path
    public: Path
    key_id: str


def _writable_folder(out: Path) -> None:
    """Make ``out`` (and its parents), or say why it cannot be: a clear error naming it."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KeyFileError(f"key folder {out}: cannot be made: {exc.strerror or exc}") from None
    if not out.is_dir():
        raise KeyFileError(f"key folder {out}: not a folder")
    if not os.access(out, os.W_OK | os.X_OK):
        raise KeyFileError(f"key folder {out}: not writable by this user")


def write_keypair(out_dir: str | Path, force: bool = False, signer: Signer | None = None,
                  name: str = "coordinator") -> KeyPair:
    """A new key pair in ``out_dir``: ``<name>.key`` (mode 0600, created so, never widened)
    and ``<name>.pub``. Refuses to overwrite unless ``force``; a folder that cannot be made or
    written is named, and nothing is written."""
    serialization, _ = _crypto()
    out = Path(out_dir)
    _writable_folder(out)
    priv, pub = out / f"{name}.key", out / f"{name}.pub"
    if not force:
        for p in (priv, pub):
            if p.exists():
                raise KeyFileError(f"{p}: exists; give --force to replace the key pair (every "
                                   "node holding its public key must then get the new one)")
    s = signer or Signer.generate()
    pem = s.key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                              serialization.NoEncryption())
    if force:
        priv.unlink(missing_ok=True)
    try:
        fd = os.open(priv, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(pem)
        os.chmod(priv, 0o600)  # whatever the umask
        pub.write_bytes(s.public_key.public_bytes(
            serialization.Encoding.PEM, serialization.PublicFormat.SubjectPublicKeyInfo))
    except OSError as exc:
        raise KeyFileError(f"key folder {out}: cannot write {exc.filename or name}: "
                           f"{exc.strerror or exc}") from None
    return KeyPair(priv, pub, s.key_id)


# -- key rings: one key pair per node of a graph --------------------------------------------
KEY_COORDINATOR, KEY_PLANT, KEY_SUPERVISOR = "coordinator", "plant", "supervisor"  #: key names of the roles


def ring_names(dc_ids: Sequence[str]) -> list[str]:
    """The key pairs a graph needs: the coordinator's, the plant's, the supervisor's, and one
    per agent, named by its DC."""
    return [KEY_COORDINATOR, KEY_PLANT, KEY_SUPERVISOR, *dc_ids]


@dataclass(frozen=True)
class KeyRing:
    """A folder of key pairs, ``<name>.key`` (0600) and ``<name>.pub``: each node takes its own
    private key (``signing_key``) and the folder for the public keys it trusts
    (``trusted_keys``; only ``*.pub`` files are read from it)."""

    dir: Path
    key_ids: dict[str, str]

    def private(self, name: str) -> Path:
        return self.dir / f"{name}.key"

    def public(self, name: str) -> Path:
        return self.dir / f"{name}.pub"

    def params(self, name: str) -> dict[str, str]:
        """The node parameters of the node that signs as ``name``."""
        return {"signing_key": str(self.private(name)), "trusted_keys": str(self.dir)}


def write_keyring(out_dir: str | Path, names: Sequence[str], force: bool = False) -> KeyRing:
    """A key pair per name in ``out_dir`` (refused, before anything is written, where one
    exists and not ``force``)."""
    out = Path(out_dir)
    _writable_folder(out)
    if not force:
        for n in names:
            for p in (out / f"{n}.key", out / f"{n}.pub"):
                if p.exists():
                    raise KeyFileError(f"{p}: exists; give --force to replace the graph's keys "
                                       "(every node must then get the new ones)")
    return KeyRing(out, {n: write_keypair(out, force, name=n).key_id for n in names})


_EPHEMERAL: list[Path] = []


def _remove_ephemeral() -> None:
    for d in _EPHEMERAL:
        shutil.rmtree(d, ignore_errors=True)


def ephemeral_keyring(names: Sequence[str]) -> KeyRing:
    """A key ring for one run (``keys: auto``): a fresh private temp folder (0700), removed when
    this process exits. Nodes read their keys when they start, respawned ones too, so the folder
    lives as long as the launcher."""
    d = Path(tempfile.mkdtemp(prefix="tac-keys-"))
    if not _EPHEMERAL:
        atexit.register(_remove_ephemeral)
    _EPHEMERAL.append(d)
    return write_keyring(d, names)


def check_keypair(private: str | Path, public: str | Path) -> str:
    """Both files load and belong together; their key id."""
    s = load_signer(private)
    pk = load_public_key(public)
    if key_id_of(pk) != s.key_id:
        raise KeyFileError(f"public key file {public} (key id {key_id_of(pk)}) does not belong "
                           f"to private key file {private} (key id {s.key_id})")
    return s.key_id


def check_keyring(folder: str | Path, names: Sequence[str]) -> KeyRing:
    """Every named pair there, loading and belonging together (a graph's lasting keys, checked
    before any node starts)."""
    d = Path(folder)
    if not d.is_dir():
        raise KeyFileError(f"key folder {d}: missing (make it with `tac keys init --graph FILE`)")
    return KeyRing(d, {n: check_keypair(d / f"{n}.key", d / f"{n}.pub") for n in names})


def load_trusted(folder: str | Path, names: Sequence[str]) -> dict[str, object]:
    """The public keys ``<name>.pub`` of ``folder`` a node trusts, by name; a missing one is
    named (which node's key it is, and where it was looked for)."""
    d = Path(folder)
    if not d.is_dir():
        raise KeyFileError(f"trusted key folder {d}: missing or not a folder")
    out = {}
    for n in names:
        p = d / f"{n}.pub"
        if not p.exists():
            raise KeyFileError(f"trusted key folder {d}: no {p.name} (the public key of {n}; "
                               f"`tac keys init --graph FILE` makes one per node of the graph)")
        out[n] = load_public_key(p)
    return out


# -- signed statuses, events, frames and batches ---------------------------------------------
def _field(msg, path: str):
    for part in path.split("."):
        msg = getattr(msg, part)
    return msg


def _num_array(v, dtype: str) -> bytes:
    import numpy as np

    a = np.frombuffer(bytes(v), np.uint8) if isinstance(v, (bytes, bytearray)) else \
        np.asarray(v)
    a = a.astype(dtype, copy=False).reshape(-1)
    return struct.pack(">I", a.size) + a.tobytes()


def _scalar(code: str):
    return lambda v: struct.pack(f">{code}", v)


def _array(dtype: str):
    return lambda v: _num_array(v, dtype)


_PACK = {"s": _str, "?": lambda v: struct.pack(">B", bool(v)),
         "S": lambda v: struct.pack(">I", len(v)) + b"".join(_str(x) for x in v),
         **{c: _scalar(c) for c in "BHIiQd"},
         **{f"{c}[]": _array(dt) for c, dt in (("B", ">u1"), ("H", ">u2"), ("I", ">u4"),
                                                ("i", ">i4"), ("Q", ">u8"), ("d", ">f8"))}}


@dataclass(frozen=True)
class SignedKind:
    """A message type whose every field is signed: the domain tag ``TAC1/<name>``, the key id,
    then each field in this order (``fields``: attribute path, format: ``s`` string, ``S``
    string list, ``?`` bool, a struct code, or ``<code>[]`` an array), then the header stamp
    (i64 ns). The bytes are read from the message object itself, on both sides. ``repeats``:
    its sender may send the same message twice at one stamp (an agent's status while sim time
    stands still), so a copy of one taken is skipped quietly; otherwise a copy is a replay."""

    name: str
    fields: tuple[tuple[str, str], ...]
    repeats: bool = False

    def bytes_of(self, key_id: str, msg) -> bytes:
        st = msg.header.stamp
        parts = [b"TAC1/", self.name.encode(), b"\0", _str(key_id)]
        parts += [_PACK[fmt](_field(msg, path)) for path, fmt in self.fields]
        parts.append(struct.pack(">q", stamp_ns(st.sec, st.nanosec)))
        return b"".join(parts)


DC_STATUS = SignedKind("DcStatus", (
    ("header.frame_id", "s"), ("dc_id", "s"), ("applied_q", "d"), ("in_service", "?"),
    ("decision_id", "Q"), ("p_osc_pu", "d"), ("p_ref_pu", "d"), ("command_latency_s", "d")),
    repeats=True)
FAULT_EVENT = SignedKind("FaultEvent", (
    ("header.frame_id", "s"), ("event_id", "Q"), ("kind", "B"), ("bus", "i"),
    ("fault_time_s", "d"), ("clear_time_s", "d")))
PMU_FRAME = SignedKind("PmuFrame", (
    ("header.frame_id", "s"), ("frame_index", "Q"), ("channel_names", "S"), ("values", "d[]"),
    ("quality", "B[]"), ("repair_count", "I"), ("worst_latency_s", "d")))
PMU_BATCH = SignedKind("PmuBatch", (
    ("header.frame_id", "s"), ("pmu_ids", "S"), ("stamp_sec", "i[]"), ("stamp_nanosec", "I[]"),
    ("seq", "Q[]"), ("bus", "i[]"), ("frequency_hz", "d[]"), ("rocof_hz_s", "d[]"),
    ("voltage_pu", "d[]"), ("voltage_angle_rad", "d[]"), ("stat", "H[]"), ("flow_count", "H[]"),
    ("flow_ids", "S"), ("flow_mw", "d[]")))


def sign_message(signer: Signer | None, kind: SignedKind, msg):
    """Fill ``msg.key_id`` and ``msg.signature`` (every other field, header stamp included,
    set first); unchanged when ``signer`` is None (insecure). Returns ``msg``."""
    if signer is not None:
        msg.key_id = signer.key_id
        msg.signature = signer.key.sign(kind.bytes_of(signer.key_id, msg))
    return msg


DUPLICATE = "duplicate"  #: a copy of a message already taken: skipped, counted, not an error


@dataclass
class MessageVerifier:
    """A receiver's check of one kind of signed message from its known senders (``keys``: the
    sender's name, e.g. the DC or ``plant``, -> its public key). :meth:`check` says, in this
    order: ``unsigned``; ``wrong key id`` (not the key of the sender it claims to be, e.g. an
    agent's key on another DC's topic); ``bad signature`` (forged, or altered after signing);
    ``stale`` / ``future`` (stamp more than ``window_s`` off the receiver's clock: a replay to a
    receiver that has no order state yet, a restarted one); ``replayed`` (stamped before the
    last message taken from that sender's stream, or a copy of one taken). A stream is a
    sender's messages of one ``header.frame_id`` (the plant's ``grid``, an agent's DC): the frame
    id is signed, so only the key's holder can open another stream, and a replay is checked
    against the stream it came from. A copy of a status (a kind
    that ``repeats``) returns :data:`DUPLICATE` instead: skipped, it says nothing new. None:
    take it."""

    kind: SignedKind
    keys: dict[str, object]
    window_s: float = DEFAULT_WINDOW_S
    key_ids: dict[str, str] = field(default_factory=dict)
    last: dict[tuple[str, str], tuple[int, set[bytes]]] = field(default_factory=dict)
    accepted: int = 0
    duplicates: int = 0
    rejected: int = 0

    def __post_init__(self) -> None:
        if not (self.window_s > 0 and math.isfinite(self.window_s)):
            raise ConfigError(f"{self.kind.name} stamp window {self.window_s!r} s: must be > 0")
        self.key_ids = {n: key_id_of(k) for n, k in self.keys.items()}

    def check(self, sender: str, msg, now_ns: int) -> str | None:
        why = self._why(sender, msg, int(now_ns))
        if why is None:
            self.accepted += 1
        elif why == DUPLICATE:
            self.duplicates += 1
        else:
            self.rejected += 1
        return why

    def _why(self, sender: str, msg, now: int) -> str | None:
        from cryptography.exceptions import InvalidSignature

        what = self.kind.name
        sig = bytes(msg.signature)
        if not sig:
            return f"unsigned {what} (no signature)"
        want = self.key_ids.get(sender)
        if want is None:
            return f"{what} from {sender!r}, whose key this node does not hold"
        if msg.key_id != want:
            return f"wrong key id {msg.key_id!r} ({sender}'s key is {want!r})"
        try:
            signed = self.kind.bytes_of(msg.key_id, msg)
        except (struct.error, TypeError, ValueError, OverflowError, AttributeError) as exc:
            return f"bad signature (a field cannot be encoded: {exc})"
        try:
            self.keys[sender].verify(sig, signed)
        except (InvalidSignature, ValueError):
            return f"bad signature (forged or altered {what})"
        st = msg.header.stamp
        stamp = stamp_ns(st.sec, st.nanosec)
        age = (now - stamp) / NS
        if abs(age) > self.window_s:
            side = "stale" if age > 0 else "future"
            note = " (sent before its node had the graph's clock)" if stamp == 0 else ""
            return (f"{side} stamp: t={stamp / NS:.3f} s is {abs(age):.3f} s "
                    f"{'before' if age > 0 else 'after'} this node's clock (window "
                    f"{self.window_s:g} s){note}")
        stream = (sender, str(msg.header.frame_id))  # a sender's stream: one frame id
        last = self.last.get(stream)
        if last is not None:
            if stamp < last[0]:
                return (f"replayed: stamped t={stamp / NS:.3f} s, before the last {what} taken "
                        f"from {sender} (t={last[0] / NS:.3f} s)")
            if stamp == last[0]:
                if sig in last[1]:
                    return DUPLICATE if self.kind.repeats else (
                        f"replayed: a copy of a {what} already taken (t={stamp / NS:.3f} s)")
                last[1].add(sig)
                return None
        self.last[stream] = (stamp, {sig})
        return None


# -- verification ------------------------------------------------------------------------------
def verify_decision(public_key, key_id: str, signature: bytes, decision_id: int, event_id: int,
                    dc_ids: Sequence[str], q: Sequence[float], stamp: int) -> str | None:
    """Why a CoordinationDecision is not the holder of ``public_key``'s, or None."""
    from cryptography.exceptions import InvalidSignature

    if not signature:
        return "unsigned decision (no signature)"
    want = key_id_of(public_key)
    if key_id != want:
        return f"wrong key id {key_id!r} (the key held is {want!r})"
    try:
        public_key.verify(bytes(signature), decision_bytes(key_id, decision_id, event_id, dc_ids,
                                                           q, stamp))
    except (InvalidSignature, ValueError):
        return "bad signature (forged or altered decision)"
    return None


@dataclass
class _Last:
    decision_id: int
    q: float
    stamp: int


@dataclass
class CommandVerifier:
    """An agent's check of every command before it is queued (see the module docstring).

    ``check`` returns None (accepted; the DC's state moves on) or the reason of the refusal
    (nothing changes). Counts: ``accepted``, ``retransmissions`` (among the accepted),
    ``rejected``."""

    public_key: object
    window_s: float = DEFAULT_WINDOW_S
    key_id: str = ""
    last: dict[str, _Last] = field(default_factory=dict)
    accepted: int = 0
    retransmissions: int = 0
    rejected: int = 0

    def __post_init__(self) -> None:
        if not (self.window_s > 0 and math.isfinite(self.window_s)):
            raise ConfigError(f"command stamp window {self.window_s!r} s: must be > 0")
        self.key_id = key_id_of(self.public_key)

    @classmethod
    def from_file(cls, path: str | Path, window_s: float = DEFAULT_WINDOW_S) -> CommandVerifier:
        return cls(load_public_key(path), window_s)

    def check(self, dc_id: str, decision_id: int, q: float, stamp: int, key_id: str,
              signature: bytes, now: int) -> str | None:
        """``stamp`` and ``now`` (the agent's clock) in integer nanoseconds."""
        why = self._why(dc_id, int(decision_id), float(q), int(stamp), key_id, signature,
                        int(now))
        if why is None:
            self.accepted += 1
        else:
            self.rejected += 1
        return why

    def _why(self, dc_id, decision_id, q, stamp, key_id, signature, now) -> str | None:
        from cryptography.exceptions import InvalidSignature

        if not signature:
            return "unsigned command (no signature)"
        if key_id != self.key_id:
            return f"wrong key id {key_id!r} (this agent trusts {self.key_id!r})"
        try:
            self.public_key.verify(bytes(signature),
                                   command_bytes(key_id, decision_id, dc_id, q, stamp))
        except (InvalidSignature, ValueError):
            return "bad signature (forged or altered command)"
        age = (now - stamp) / NS
        if abs(age) > self.window_s:
            from tac.runtime.clock import clock_mismatch

            clock = clock_mismatch(stamp / NS, now / NS)
            side = "stale" if age > 0 else "future"
            return (f"{side} stamp: decision {decision_id} stamped t={stamp / NS:.3f} s, "
                    f"{abs(age):.3f} s {'before' if age > 0 else 'after'} this agent's clock "
                    f"(window {self.window_s:g} s)" + (f"; {clock}" if clock else ""))
        last = self.last.get(dc_id)
        if last is not None:
            if decision_id < last.decision_id:
                return (f"replayed: decision {decision_id} is older than the last accepted "
                        f"decision {last.decision_id}")
            if decision_id == last.decision_id:
                if q != last.q:
                    return (f"conflicting: decision {decision_id} was accepted with "
                            f"q={last.q:g}, this command says q={q:g}")
                if stamp <= last.stamp:
                    return (f"replayed: decision {decision_id} stamped t={stamp / NS:.3f} s, "
                            f"not after the command already accepted (t={last.stamp / NS:.3f} s)")
                self.retransmissions += 1
        self.last[dc_id] = _Last(decision_id, q, stamp)
        return None


def refusals(verifier: MessageVerifier | None, sender: str, msg, now_s: float, topic: str
             ) -> list | None:
    """A role application's check of a signed input: None, take it (always when ``verifier``
    is None: insecure); else the effects of not taking it: none for a duplicate, a Refused
    (ERROR on /diagnostics, rate-limited) with the reason otherwise."""
    from tac.runtime.clock import to_ns
    from tac.runtime.effects import Refused

    if verifier is None:
        return None
    why = verifier.check(sender, msg, to_ns(now_s))
    if why is None:
        return None
    return [] if why == DUPLICATE else [Refused(topic, why)]
