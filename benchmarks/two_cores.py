"""The two exact two-core changes of stop 38, timed on their own.

    OMP_NUM_THREADS=2 OPENBLAS_NUM_THREADS=2 MKL_NUM_THREADS=2 .venv/bin/python benchmarks/two_cores.py \
        --json docs/results/two_cores.json

* Graph distances: 64 Dijkstra rows (seeded random sources) on the full shape of
  ``cuts_cat_shape_1`` (10,000 vertices), best of ``--repeats``: in this process; split
  over two threads (scipy's Dijkstra holds the GIL, so this gains nothing); half in a
  :class:`partialmatch.geometry.DistanceWorker`. The rows are checked to be the same
  numbers.
* Similarity maxima: :func:`partialmatch.anchors.block_maxima` of one 10,000 × 5,000
  block of a similarity pass (random unit features of 128 dimensions), in one thread and
  in two. The results are checked to be the same numbers.
* Rows per pair: how many rows the matcher's graph distances compute on ``--pairs``
  (the second match of each pair, whose first warmed the caches), and the worker
  process's memory (PSS, from ``/proc``) after them.

Prints the figures and saves them to ``--json``. Run it with the machine to itself.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np


def best(f, repeats: int) -> float:
    """The least wall-clock seconds of ``repeats`` calls of ``f``."""
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return min(out)


def pss_mib(pid: int) -> float | None:
    """The proportional set size of process ``pid`` in MiB (``None`` where ``/proc`` lacks it)."""
    try:
        for line in open(f"/proc/{pid}/smaps_rollup"):
            if line.startswith("Pss:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def main() -> None:
    import torch
    from partialmatch.anchors import block_maxima
    from partialmatch.bench import BenchConfig, checkpoint_for_pair, run_pair
    from partialmatch.datasets import load_pairs
    from partialmatch.geometry import DistanceWorker, dijkstra_rows, edge_graph
    from partialmatch.matching import NetworkFeatures, PartialMatcher
    from partialmatch.training import default_split_path, read_split

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--pairs", default="cuts_cat_shape_1,cuts_cat_shape_5")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(2)
    out: dict = {"threads": 2, "repeats": args.repeats}

    full = next(iter(load_pairs("shrec16-cuts", args.data_dir, names=["cuts_cat_shape_1"]))).full
    g = edge_graph(full)
    src = np.sort(np.random.default_rng(0).choice(full.n_verts, 64, replace=False))
    worker = DistanceWorker()
    t = time.perf_counter()
    while not worker.ready and worker.failed is None and time.perf_counter() - t < 60:
        time.sleep(0.01)
    out["worker_start_seconds"] = time.perf_counter() - t
    ref = dijkstra_rows(g, src)
    with ThreadPoolExecutor(2) as pool:
        def threads():
            return np.vstack(list(pool.map(lambda s: dijkstra_rows(g, s), np.array_split(src, 2))))

        same = bool(np.array_equal(threads(), ref) and np.array_equal(worker.rows(g, src), ref))
        out["dijkstra_64_rows"] = {"vertices": full.n_verts, "same_numbers": same,
                                   "one_process": best(lambda: dijkstra_rows(g, src), args.repeats),
                                   "two_threads": best(threads, args.repeats),
                                   "worker": best(lambda: worker.rows(g, src), args.repeats)}
    worker.close()

    rng = np.random.default_rng(0)
    Ff, Fp = (rng.standard_normal((n, 128)).astype(np.float32) for n in (10000, 5000))
    Ff /= np.linalg.norm(Ff, axis=1, keepdims=True)
    Fp /= np.linalg.norm(Fp, axis=1, keepdims=True)
    S = Ff @ Fp.T
    with ThreadPoolExecutor(1) as pool:
        same = all(np.array_equal(a, b) for a, b in zip(block_maxima(S), block_maxima(S, pool)))
        out["block_maxima_10000x5000"] = {"same_numbers": bool(same),
                                          "one_thread": best(lambda: block_maxima(S), args.repeats),
                                          "two_threads": best(lambda: block_maxima(S, pool), args.repeats)}

    split = read_split(default_split_path())
    config = BenchConfig(methods=("lbo",), geodesic_samples=0)
    rows_of: dict = {}
    asked: list[int] = []
    rows = DistanceWorker.rows

    def counting(self, graph, sources):
        asked.append(len(sources))
        return rows(self, graph, sources)

    DistanceWorker.rows = counting
    try:
        for pair in load_pairs("shrec16-cuts", args.data_dir, names=args.pairs.split(",")):
            m = PartialMatcher(NetworkFeatures(checkpoint_for_pair("shrec16-cuts", pair.name, None, split)))
            run_pair(pair, {"net": m, "wks": None}, config)
            asked.clear()
            res = run_pair(pair, {"net": m, "wks": None}, config)["methods"]["lbo"]
            w = m._distance_worker._worker
            rows_of[pair.name] = {"calls": len(asked), "rows": int(sum(asked)), "seconds": res["seconds"],
                                  "worker_pss_mib": pss_mib(w._process.pid) if w is not None else None}
    finally:
        DistanceWorker.rows = rows
    out["rows_per_pair"] = rows_of

    d, b = out["dijkstra_64_rows"], out["block_maxima_10000x5000"]
    print(f"worker ready after {out['worker_start_seconds']:.2f} s")
    print(f"64 Dijkstra rows of {d['vertices']} vertices: one process {d['one_process']:.3f} s, two threads "
          f"{d['two_threads']:.3f} s, with the worker {d['worker']:.3f} s (same numbers: {d['same_numbers']})")
    print(f"block maxima 10000 x 5000: one thread {b['one_thread']:.3f} s, two {b['two_threads']:.3f} s "
          f"(same numbers: {b['same_numbers']})")
    for name, r in rows_of.items():
        print(f"{name}: {r['rows']} rows in {r['calls']} calls, {r['seconds']:.2f} s, worker "
              f"{r['worker_pss_mib']:.0f} MiB" if r["worker_pss_mib"] is not None else f"{name}: {r}")
    if args.json:
        from partialmatch.bench import write_result

        write_result(args.json, out)


if __name__ == "__main__":
    main()
