"""Authenticated commands: the coordinator signs every SwitchCommand and CoordinationDecision with
its Ed25519 key; each agent verifies a command before it queues it. ROS-free: plain values in,
a reason string out; the nodes only wire it (docs/DESIGN.md, "Authenticated commands").

Why: DDS-Security (SROS2) is not available with the Jazzy wheels (the fastrtps wheel is built
without its security plugins), so any process on the domain can publish on ``ibr/<dc>/q_cmd``.
The signature is checked in our own messages instead. Library: ``cryptography`` (PyCA), Ed25519
from its hazmat primitives, backed by OpenSSL.

**Canonical bytes.** A signature covers a fixed, length-prefixed big-endian encoding (never a
ROS serialisation, so it does not depend on the middleware), starting with a domain tag so that a
command's signature can never pass as a decision's:

* command: ``b"TAC1/SwitchCommand\\0"``, key id, decision id (u64), dc id, q (IEEE float64),
  stamp (i64 nanoseconds: ``header.stamp.sec * 1e9 + header.stamp.nanosec``, exactly as sent);
* decision: ``b"TAC1/CoordinationDecision\\0"``, key id, decision id (u64), event id (u64), the
  number of DCs (u32) then each dc id, then each q (float64), stamp (i64 ns).

Strings are UTF-8 behind a u32 length. The key id is the first 8 bytes (16 hex digits) of the
SHA-256 of the raw 32-byte public key, so a key pair names itself.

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

Not covered: confidentiality (commands travel in clear), DcStatus and every other topic (not
signed), a coordinator restarted after it has decided (its decision ids restart at 1, so the
agents refuse them as replays until they restart too), an agent restarted (it starts with no
state: a genuine command younger than the window can be replayed to it once), key revocation.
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
PRIVATE_NAME, PUBLIC_NAME = "coordinator.key", "coordinator.pub"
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


def write_keypair(out_dir: str | Path, force: bool = False, signer: Signer | None = None
                  ) -> KeyPair:
    """A new key pair in ``out_dir``: ``coordinator.key`` (mode 0600, created so, never widened)
    and ``coordinator.pub``. Refuses to overwrite unless ``force``."""
    serialization, _ = _crypto()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    priv, pub = out / PRIVATE_NAME, out / PUBLIC_NAME
    if not force:
        for p in (priv, pub):
            if p.exists():
                raise KeyFileError(f"{p}: exists; give --force to replace the key pair (every "
                                   "agent must then get the new public key)")
    s = signer or Signer.generate()
    pem = s.key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                              serialization.NoEncryption())
    if force:
        priv.unlink(missing_ok=True)
    fd = os.open(priv, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(pem)
    os.chmod(priv, 0o600)  # whatever the umask
    pub.write_bytes(s.public_key.public_bytes(serialization.Encoding.PEM,
                                              serialization.PublicFormat.SubjectPublicKeyInfo))
    return KeyPair(priv, pub, s.key_id)


_EPHEMERAL: list[Path] = []


def _remove_ephemeral() -> None:
    for d in _EPHEMERAL:
        shutil.rmtree(d, ignore_errors=True)


def ephemeral_keypair() -> KeyPair:
    """A key pair for one run (``keys: auto``): a fresh private temp folder (0700), removed when
    this process exits. Nodes read their key when they start, respawned ones too, so the folder
    lives as long as the launcher."""
    d = Path(tempfile.mkdtemp(prefix="tac-keys-"))
    if not _EPHEMERAL:
        atexit.register(_remove_ephemeral)
    _EPHEMERAL.append(d)
    return write_keypair(d)


def check_keypair(private: str | Path, public: str | Path) -> str:
    """Both files load and belong together; their key id."""
    s = load_signer(private)
    pk = load_public_key(public)
    if key_id_of(pk) != s.key_id:
        raise KeyFileError(f"public key file {public} (key id {key_id_of(pk)}) does not belong "
                           f"to private key file {private} (key id {s.key_id})")
    return s.key_id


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
