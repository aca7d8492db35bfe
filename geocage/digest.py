"""Hashing helpers shared by the store, the in-memory caches of meshes and bodies, and
the reports: canonical JSON, SHA-256 of bytes and files, and a digest of arrays."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path


def canonical_json(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def array_digest(*arrays, extra: object = None) -> str:
    """Hex SHA-256 of arrays (their shapes, dtypes and bytes) and of ``repr(extra)``: a
    key for in-memory caches of results computed from meshes."""
    import numpy as np

    digest = hashlib.sha256(repr(extra).encode())
    for array in arrays:
        array = np.ascontiguousarray(array)
        digest.update(f"{array.dtype.str}{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
