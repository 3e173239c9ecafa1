"""How long the numeric libraries' idle threads spin before they sleep.

After a parallel region, OpenBLAS's threads (numpy's and scipy's products: the
similarity passes) spin for ``2**OPENBLAS_THREAD_TIMEOUT`` cycles (default 2**28,
about a tenth of a second on a 2–3 GHz core) and GNU OpenMP's (torch's, and MKL's
inside torch) for ``GOMP_SPINCOUNT`` loops (300,000 unless ``OMP_WAIT_POLICY`` is set)
before they sleep. On a CPU with few cores a spinning thread holds the core that the
pipeline's next step wants: the other library's threads, or the distance worker's
Dijkstra (:class:`partialmatch.geometry.DistanceWorker`). The variables change when
threads sleep, never what they compute.

Each library reads its variable once, when it loads, so :func:`short_thread_waits` has
to run before numpy, scipy and torch are imported: the ``partialmatch`` command calls
it first thing. A Python program that wants the same sets the variables itself (or
calls the function before its first numpy import). A variable already set is kept, so
``OPENBLAS_THREAD_TIMEOUT=28 GOMP_SPINCOUNT=300000 partialmatch …`` runs with the
libraries' own defaults. Measured in ``benchmarks/thread_waits.py`` (docs/status.md).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, MutableMapping

#: the spin limits :func:`short_thread_waits` sets: OpenBLAS's least (2**4 cycles) and a
#: tenth of GNU OpenMP's default spin count (``benchmarks/thread_waits.py``, setting ``short``)
SHORT_WAITS: dict[str, str] = {"OPENBLAS_THREAD_TIMEOUT": "4", "GOMP_SPINCOUNT": "30000"}

#: the modules that read the variables when they load (``scipy`` through its own OpenBLAS)
READERS = ("numpy", "scipy", "torch")


def short_thread_waits(environ: MutableMapping[str, str] | None = None,
                       loaded: Mapping[str, object] | None = None) -> dict[str, str]:
    """Set each variable of :data:`SHORT_WAITS` that ``environ`` (``os.environ``) lacks,
    provided none of :data:`READERS` is in ``loaded`` (``sys.modules``) yet; returns the
    variables it set (``{}`` when a reader has loaded: it would not see them, and child
    processes are left as the parent runs)."""
    environ = os.environ if environ is None else environ
    loaded = sys.modules if loaded is None else loaded
    if any(name in loaded for name in READERS):
        return {}
    added = {k: v for k, v in SHORT_WAITS.items() if k not in environ}
    environ.update(added)
    return added
