"""MAVLink 2 message signing of the run: its key on disk and the check of a signature.

It owns the run's signing secret on disk (written mode 0600 from the start,
refused when others can read it, a passphrase derived as MAVProxy's ``signing
setup`` derives it), the signing timestamp, and the verdict on a received packet's
signature (``signature_verdict``).  The check is done here rather than by
pymavlink's parser because the parser's replay window is advanced before the
signature is verified, so one wrongly signed packet with a large timestamp could
lock out the real key; here a stream's timestamp only moves on a good signature.
"""
from __future__ import annotations

import hashlib
import os
import stat
import time
from pathlib import Path

SIGNING_EPOCH_UNIX_S = 1420070400        # MAVLink 2 signing timestamps: 10 us since 2015-01-01
NEW_STREAM_WINDOW = 6_000_000            # 60 s in 10 us units (MAVLink signing spec)


class SigningKeyError(ValueError):
    """A signing key file that must not be used; the message says why and the fix."""


def signing_timestamp(unix_s: float | None = None) -> int:
    """MAVLink 2 signing timestamp (10 us units since 2015-01-01) for a Unix time."""
    t = time.time() if unix_s is None else unix_s
    return int(max(0.0, t - SIGNING_EPOCH_UNIX_S) * 100_000)


def key_from_passphrase(passphrase: str) -> bytes:
    """32-byte signing key as MAVProxy derives it (``signing setup`` / ``signing key``:
    SHA-256 of the ASCII passphrase, mavproxy_signing.passphrase_to_key)."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def write_private_file(path: str | Path, text: str) -> Path:
    """Create ``path`` with mode 0600 from the start (never readable by others, not even
    for the moment a chmod after the write would leave) and write ``text``; an existing
    file is refused, so a stale or planted key is never reused."""
    path = Path(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o600)
    with os.fdopen(fd, "w", encoding="ascii") as f:
        f.write(text)
    return path


def load_signing_key(path: str | Path, *, passphrase: bool = False) -> bytes:
    """The 32-byte key from a private file: 64 hex digits, or (``passphrase``) a
    passphrase derived as MAVProxy derives it.  Raises SigningKeyError naming the
    file, the problem and the fix."""
    path = Path(path)
    what = "passphrase" if passphrase else "key"
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError as e:
        raise SigningKeyError(f"signing {what} file {path}: cannot open ({e.strerror})") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())   # of the file opened, not of whatever the path names later
        if not stat.S_ISREG(st.st_mode):
            raise SigningKeyError(f"signing {what} file {path}: not a regular file")
        if st.st_mode & 0o077:
            raise SigningKeyError(f"signing {what} file {path} has mode {stat.S_IMODE(st.st_mode):04o}: "
                                  f"group or others may read it — chmod 600 {path}")
        if hasattr(os, "getuid") and st.st_uid != os.getuid():
            raise SigningKeyError(f"signing {what} file {path} belongs to another user (uid {st.st_uid})")
        raw = f.read(4097)
    try:
        text = raw.decode("ascii").strip()
    except UnicodeDecodeError:
        raise SigningKeyError(f"signing {what} file {path}: not ASCII text — expected "
                              + ("a passphrase (MAVProxy: signing key PASSPHRASE)" if passphrase
                                 else "64 hex digits")) from None
    if passphrase:
        if not text or len(text) > 4096 or any(c.isspace() for c in text):
            raise SigningKeyError(f"signing passphrase file {path}: expected one word of 1 to 4096 ASCII "
                                  "characters without spaces (MAVProxy's signing key takes one word)")
        return key_from_passphrase(text)
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != 32:
        raise SigningKeyError(f"signing key file {path}: expected 64 hex digits (a 32-byte key), "
                              f"got {len(text)} characters")
    return key


# why a message whose signature_verdict is not "ok" was refused, as a ground station reads it
SIGNATURE_TEXT = {"unsigned": "not signed with the run key", "bad_signature": "bad signature",
                   "replay": "replayed or stale signature"}


def signature_verdict(buf: bytes, secret_key: bytes | None, streams: dict[tuple[int, int, int], int],
                      src_system: int, src_component: int) -> str:
    """'ok', 'unsigned', 'bad_signature' or 'replay' for a received packet ``buf``.

    MAVLink 2 signing: signature = first 6 bytes of SHA-256(key + packet
    without the signature); a stream (link id, system, component) must
    present strictly increasing timestamps, and a new stream must be no
    more than 60 s behind local time (MAVLink 2 message signing spec).
    ``streams`` holds each stream's last good timestamp and moves only on "ok".
    """
    signed = len(buf) > 13 and buf[0] == 0xFD and bool(buf[2] & 0x01)
    if not signed:
        return "unsigned"
    if secret_key is None:
        return "bad_signature"
    if hashlib.sha256(secret_key + buf[:-6]).digest()[:6] != buf[-6:]:
        return "bad_signature"
    link_id = buf[-13]
    ts = int.from_bytes(buf[-12:-6], "little")
    key = (link_id, src_system, src_component)
    last = streams.get(key)
    if last is not None and ts <= last:
        return "replay"
    if last is None and ts + NEW_STREAM_WINDOW < signing_timestamp():
        return "replay"
    streams[key] = ts
    return "ok"
