"""A content-addressed disk cache of numpy arrays.

Entries are ``.npz`` files named by a SHA-256 of their inputs (array bytes,
parameters, a version string). Writes go to a temporary file in the same folder
and are renamed into place, so readers in other processes never see a partial
entry; two processes computing the same entry both write complete files and the
last rename wins. An entry that fails to load (truncated, corrupted) is deleted
and reported as missing, so it is recomputed rather than trusted.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from partialmatch.io import atomic_path

ENV_VAR = "PARTIALMATCH_CACHE"


class Cache:
    """A folder of cached array bundles."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)

    def __bool__(self) -> bool:
        return True

    def __repr__(self) -> str:
        return f"Cache({str(self.root)!r})"

    @staticmethod
    def key(kind: str, version: str, *arrays: np.ndarray, **params) -> str:
        """A hex digest of ``kind``, ``version``, the arrays' dtype/shape/bytes and the params."""
        h = hashlib.sha256()
        h.update(f"{kind}\0{version}\0".encode())
        for a in arrays:
            a = np.ascontiguousarray(a)
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
        h.update(json.dumps(params, sort_keys=True, default=str).encode())
        return f"{kind}-{h.hexdigest()[:40]}"

    def path(self, key: str) -> Path:
        return self.root / f"{key}.npz"

    def load(self, key: str) -> dict[str, np.ndarray] | None:
        """The arrays stored under ``key``, or ``None`` if absent or unreadable."""
        p = self.path(key)
        if not p.exists():
            return None
        try:
            with np.load(p, allow_pickle=False) as z:
                return {name: z[name] for name in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError):
            try:
                p.unlink()
            except OSError:
                pass
            return None

    def save(self, key: str, **arrays: np.ndarray) -> Path:
        """Store ``arrays`` under ``key`` atomically."""
        p = self.path(key)
        with atomic_path(p) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)
        return p


def default_cache() -> Cache | None:
    """The cache in ``$PARTIALMATCH_CACHE`` (empty string: none), else ``~/.cache/partialmatch``."""
    root = os.environ.get(ENV_VAR)
    if root is None:
        root = os.path.join(os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "partialmatch")
    if root == "":
        return None
    return Cache(root)
