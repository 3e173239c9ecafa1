"""Speed of two steps of the anchors: the nearest-signature search and Dijkstra.

    OMP_NUM_THREADS=2 OPENBLAS_NUM_THREADS=2 MKL_NUM_THREADS=2 .venv/bin/python benchmarks/anchor_steps_speed.py \
        --pairs cuts_dog_shape_14 cuts_cat_shape_3 --json docs/results/anchor_steps_speed.json

For each SHREC'16 CUTS pair the default pipeline is run once (the fold model that did
not train on it) while the queries and points of every ``fmaps.nearest_rows`` call of
the multilateration are recorded (float64 graph-distance signatures, each partial
vertex against every full vertex). Each recorded call is then timed (best of
``--repeats``) with blocks of several sizes (``chunk_bytes``; 16 MiB is the default),
and its result compared with the default's. Dijkstra (scipy) from 128 seeded random
sources of the full shape is timed undirected and directed on the symmetric edge graph
(what ``geometry.graph_distances`` runs), and the distances compared.
"""

from __future__ import annotations

import argparse

import numpy as np
from timing_compare import best_of

CHUNKS_MIB = (256, 64, 16, 4)


def main() -> None:
    import torch
    from scipy.sparse.csgraph import dijkstra

    import partialmatch.fmaps as fmaps
    from partialmatch.bench import BenchConfig, run_benchmark, write_result
    from partialmatch.datasets import load_pairs
    from partialmatch.geometry import edge_graph

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", nargs="+", required=True, help="SHREC'16 CUTS pair names")
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    calls: list[tuple[str, np.ndarray, np.ndarray]] = []
    real = fmaps.nearest_rows

    def recording(queries, points, *a, **kw):
        if kw.get("dtype") == torch.float64:
            calls.append((current, np.array(queries), np.array(points)))
        return real(queries, points, *a, **kw)

    rows = {"nearest_rows": [], "dijkstra": []}
    fmaps.nearest_rows = recording
    try:
        for current in args.pairs:
            run_benchmark("shrec16-cuts", data_dir=args.data_dir, names=[current], progress=False,
                          config=BenchConfig(methods=("lbo",), geodesic_samples=0), log=lambda s: None)
    finally:
        fmaps.nearest_rows = real
    print(f"{'pair':<22} {'queries':>8} {'points':>7} " + " ".join(f"{c:>4} MiB" for c in CHUNKS_MIB) + "  same")
    for name, q, x in calls:
        ref = real(q, x, dtype=torch.float64)
        secs, same = {}, True
        for c in CHUNKS_MIB:
            secs[c], out = best_of(args.repeats, lambda: real(q, x, dtype=torch.float64, chunk_bytes=c * 2 ** 20))
            same &= bool((out == ref).all())
        rows["nearest_rows"].append({"pair": name, "queries": len(q), "points": len(x),
                                     "seconds": {str(c): s for c, s in secs.items()}, "same": same})
        print(f"{name:<22} {len(q):8d} {len(x):7d} " + " ".join(f"{secs[c]:8.3f}" for c in CHUNKS_MIB) + f"  {same}")
    for pair in load_pairs("shrec16-cuts", args.data_dir, names=args.pairs):
        g = edge_graph(pair.full)
        src = np.random.default_rng(0).choice(pair.full.n_verts, 128, replace=False)
        t_u, D_u = best_of(args.repeats, lambda: dijkstra(g, directed=False, indices=src))
        t_d, D_d = best_of(args.repeats, lambda: dijkstra(g, directed=True, indices=src))
        rows["dijkstra"].append({"pair": pair.name, "n_full": pair.full.n_verts, "undirected": t_u,
                                 "directed": t_d, "same": bool((D_u == D_d).all())})
        print(f"Dijkstra, {pair.name} full shape ({pair.full.n_verts} vertices), 128 sources: "
              f"undirected {t_u:.3f} s, directed {t_d:.3f} s, same distances: {bool((D_u == D_d).all())}")
    if args.json:
        write_result(args.json, {"threads": args.threads, "repeats": args.repeats, **rows})


if __name__ == "__main__":
    main()
