"""Speed of two steps of the anchors: the nearest-signature search and Dijkstra.

    OMP_NUM_THREADS=2 OPENBLAS_NUM_THREADS=2 MKL_NUM_THREADS=2 .venv/bin/python benchmarks/anchor_steps_speed.py \
        --pairs cuts_dog_shape_14 cuts_cat_shape_3 cuts_cat_shape_5 --json docs/results/anchor_steps_speed_stop29.json

(stop 25 ran it on the first two pairs into ``anchor_steps_speed.json``, before the
arg-min column and the row counts.)

For each SHREC'16 CUTS pair the default pipeline is run once (the fold model that did
not train on it) while the queries and points of every ``fmaps.nearest_rows`` call of
the multilateration are recorded (float64 graph-distance signatures, each partial
vertex against every full vertex). Each recorded call is then timed (best of
``--repeats``) with blocks of several sizes (``chunk_bytes``; 16 MiB is the default),
and its result compared with the default's; the default block is also timed with torch's
arg-min in place of numpy's (until stop 28). Dijkstra (scipy) from 128 seeded random
sources of the full shape is timed undirected and directed on the symmetric edge graph
(what ``geometry.graph_distances`` runs), and the distances compared. The pipeline
run also counts, per pair and shape, the graph-distance rows its calls asked for and
those computed (``geometry.GraphDistances`` computes each source once per pair, stop 29).
"""

from __future__ import annotations

import argparse

import numpy as np
from timing_compare import best_of, torch_argmin_nearest

CHUNKS_MIB = (256, 64, 16, 4)



def main() -> None:
    import torch
    from scipy.sparse.csgraph import dijkstra

    import partialmatch.fmaps as fmaps
    from partialmatch.bench import BenchConfig, run_benchmark, write_result
    from partialmatch.datasets import load_pairs
    from partialmatch.geometry import GraphDistances, edge_graph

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

    rows = {"nearest_rows": [], "dijkstra": [], "distance_rows": []}
    counted: list = []
    real_init = GraphDistances.__init__

    def counting(self, *a, **kw):
        real_init(self, *a, **kw)
        counted.append(self)

    fmaps.nearest_rows, GraphDistances.__init__ = recording, counting
    try:
        for current in args.pairs:
            counted.clear()
            run_benchmark("shrec16-cuts", data_dir=args.data_dir, names=[current], progress=False,
                          config=BenchConfig(methods=("lbo",), geodesic_samples=0), log=lambda s: None)
            for k, shape in enumerate(("full", "part")):     # anchors.pair_distances makes them (full, part)
                mine = counted[k::2]
                asked, computed = sum(d.asked for d in mine), sum(d.computed for d in mine)
                rows["distance_rows"].append({"pair": current, "shape": shape, "asked": asked, "computed": computed})
                print(f"{current:<22} {shape:<4}: graph-distance rows asked {asked}, computed {computed} "
                      f"({1 - computed / max(asked, 1):.0%} repeats)")
    finally:
        fmaps.nearest_rows, GraphDistances.__init__ = real, real_init
    print(f"{'pair':<22} {'queries':>8} {'points':>7} " + " ".join(f"{c:>4} MiB" for c in CHUNKS_MIB)
          + "  torch arg-min  same")
    for name, q, x in calls:
        ref = real(q, x, dtype=torch.float64)
        secs, same = {}, True
        for c in CHUNKS_MIB:
            secs[c], out = best_of(args.repeats, lambda: real(q, x, dtype=torch.float64, chunk_bytes=c * 2 ** 20))
            same &= bool((out == ref).all())
        t_torch, out = best_of(args.repeats, lambda: torch_argmin_nearest(q, x, dtype=torch.float64))
        same &= bool((out == ref).all())
        rows["nearest_rows"].append({"pair": name, "queries": len(q), "points": len(x),
                                     "seconds": {str(c): s for c, s in secs.items()}, "torch_argmin": t_torch,
                                     "same": same})
        print(f"{name:<22} {len(q):8d} {len(x):7d} " + " ".join(f"{secs[c]:8.3f}" for c in CHUNKS_MIB)
              + f"  {t_torch:13.3f}  {same}")
    for pair in load_pairs("shrec16-cuts", args.data_dir, names=args.pairs):
        g = edge_graph(pair.full)
        src = np.random.default_rng(0).choice(pair.full.n_verts, 128, replace=False)
        t_u, D_u = best_of(args.repeats, lambda: dijkstra(g, directed=False, indices=src))
        t_d, D_d = best_of(args.repeats, lambda: dijkstra(g, directed=True, indices=src))
        rows["dijkstra"].append({"pair": pair.name, "n_full": pair.full.n_verts, "undirected": t_u,
                                 "directed": t_d, "same": bool((D_u == D_d).all())})
        print(f"Dijkstra, {pair.name} full shape ({pair.full.n_verts} vertices), 128 sources: "
              f"undirected {t_u:.3f} s, directed {t_d:.3f} s, same distances: {bool((D_u == D_d).all())}")
    per_call = rows["nearest_rows"]
    if per_call:
        print(f"all {len(per_call)} calls, 16 MiB blocks: numpy arg-min {sum(r['seconds']['16'] for r in per_call):.2f} s,"
              f" torch arg-min {sum(r['torch_argmin'] for r in per_call):.2f} s")
    if args.json:
        write_result(args.json, {"threads": args.threads, "repeats": args.repeats, **rows})


if __name__ == "__main__":
    main()
