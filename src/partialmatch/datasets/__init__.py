"""Benchmark data sets: where they live and how to iterate their pairs.

The data folder is found through a setting, never a fixed path: an explicit
``--data-dir``, else the ``PARTIAL_DATA_DIR`` environment variable, else
``../shared/data`` relative to the working directory when it exists.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV_VAR = "PARTIAL_DATA_DIR"


def data_root(explicit: str | os.PathLike | None = None) -> Path | None:
    """The folder holding ``shrec16/``, ``pfarm/``, ``faust/``, or ``None`` if not found."""
    for cand in (explicit, os.environ.get(ENV_VAR), Path.cwd().parent / "shared" / "data", Path.cwd() / "../shared/data"):
        if cand and Path(cand).is_dir():
            return Path(cand).resolve()
    return None
