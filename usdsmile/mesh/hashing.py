"""Hashing and checksumming large arrays in two threads (hashlib and zlib release the GIL).
Pure numpy and the standard library."""

from __future__ import annotations

import hashlib
import zlib
from concurrent.futures import ThreadPoolExecutor

import numpy as np

#: below this many bytes one thread does it all (a pool's start-up would cost more)
THREADED_FROM = 8 << 20


def digests(buffers: list) -> list[bytes]:
    """SHA-256 digests of buffers, in two threads when they are large (SHA-256 has CPU
    instructions on x86 and ARM: 2x blake2b's speed on the bench machine)."""
    def one(buf) -> bytes:
        return hashlib.sha256(buf).digest()
    if sum(memoryview(b).nbytes for b in buffers) < THREADED_FROM:
        return [one(b) for b in buffers]
    with ThreadPoolExecutor(2) as pool:
        return list(pool.map(one, buffers))


def halves(array: np.ndarray) -> list[memoryview]:
    """The bytes of an array (made C-contiguous) in two halves (for two threads)."""
    raw = memoryview(np.ascontiguousarray(array)).cast("B")
    half = raw.nbytes // 2
    return [raw[:half], raw[half:]]


def digest_of(*arrays, text: str = "") -> bytes:
    """One SHA-256 digest of ``text`` and the arrays' bytes (each hashed in halves, two threads)."""
    h = hashlib.sha256(text.encode())
    for d in digests([part for a in arrays for part in halves(a)]):
        h.update(d)
    return h.digest()


def crcs(buffers) -> np.ndarray:
    """CRC32 of each buffer's (or array's) bytes, (len(buffers),) uint32, in two threads when
    they are large."""
    raw = [np.ascontiguousarray(b).reshape(-1).view(np.uint8) for b in buffers]
    if sum(r.nbytes for r in raw) < THREADED_FROM:
        return np.array([zlib.crc32(r) for r in raw], dtype=np.uint32)
    with ThreadPoolExecutor(2) as pool:
        return np.array(list(pool.map(zlib.crc32, raw)), dtype=np.uint32)
