"""Large meshes, matched decimated (``PartialMatcher(max_verts=...)``, stop 35): SHREC'16
CUTS pairs with both shapes subdivided, against the same pairs as given.

Each pair's full shape and part are subdivided ``--subdivide`` times (1-to-4 midpoint
subdivision, ``trimesh.remesh.subdivide``: the surfaces are the same, each round keeps
the vertices and adds about 3× as many; two rounds take a 10,000-vertex CUTS shape to
about 160,000), as a scanner or a remesher might give them. The default pipeline
(the fold model that did not train on the pair, the paper's protocol) then matches:

* ``given``: the pair as given (as ``partialmatch bench shrec16-cuts`` scores it);
* ``large``: the subdivided pair, with the matcher's ``max_verts`` (``--max-verts``,
  default :data:`~partialmatch.matching.DEFAULT_MAX_VERTS`): each shape above it is
  decimated to it and the results are carried back to the subdivided shapes' vertices;
* ``large-as-given`` (``--as-given``): the subdivided pair with ``max_verts=None``, the
  cost without the limit (minutes per pair).

The subdivided shapes keep the given vertices first, so each is scored on those: the
region on the given full shape's vertices (area-weighted IoU against the pair's
ground-truth region, with the given shape's vertex areas), and the map of the given
partial vertices (each image taken to its nearest given full vertex) by its geodesic
error, as the bench measures it (200 partial vertices per pair).

    OMP_NUM_THREADS=2 OPENBLAS_NUM_THREADS=2 MKL_NUM_THREADS=2 .venv/bin/python benchmarks/large_pairs.py \\
        --stride 5 --subdivide 2 --threads 2 --json docs/results/large_pairs.json
    ... benchmarks/large_pairs.py --stride 5 --subdivide 2 --threads 2 --max-verts 20000 \\
        --json docs/results/large_pairs_20k.json          # run while 20,000 was the default

With ``--p2p`` the pairs are partial-to-partial (stop 37): every ``--stride``-th pair of
the CP2P test list (``cp2p_seed0_test.txt``), both parts subdivided and matched by
``P2PMatcher`` (its ``max_verts`` decimates both by one factor) with the fold model that
held out both shapes, as ``partialmatch bench cp2p`` does, and scored on each part's
given vertices against the pair's ground-truth overlap (the mean over the two shapes of
the area-weighted scores, as the bench scores it; no map, so no geodesic error):

    OMP_NUM_THREADS=2 OPENBLAS_NUM_THREADS=2 MKL_NUM_THREADS=2 .venv/bin/python benchmarks/large_pairs.py \\
        --p2p --stride 5 --subdivide 2 --threads 2 --json docs/results/large_pairs_p2p.json

Prints the mean IoU, geodesic error and seconds per pair of each variant, and the
vertex counts; finished pairs are kept beside ``--json`` and skipped when the same
command is run again.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

VARIANTS = ("given", "large", "large-as-given")


def subdivided(mesh, times: int):
    """``mesh`` after ``times`` 1-to-4 midpoint subdivisions (the discretisation
    benchmark's :func:`~discretisation.subdivide`); its vertices come first."""
    from discretisation import subdivide

    for _ in range(times):
        mesh = subdivide(mesh)
    return mesh


def scored(res, pair, samples: int) -> dict:
    """IoU (and precision, recall) on the given full shape's vertices and the mean geodesic
    error of the given partial vertices' map, of a result on ``pair`` or on its
    subdivision (whose first vertices are the given ones)."""
    from scipy.spatial import cKDTree

    from partialmatch.metrics import geodesic_errors, region_scores

    n_full, n_part = pair.full.n_verts, pair.part.n_verts
    s = region_scores(res.region[:n_full], pair.gt_region(), pair.full_areas)
    pmap = res.map[:n_part]
    if res.full.n_verts > n_full:               # a subdivision's vertex: its nearest given vertex
        pmap = cKDTree(pair.full.vertices).query(res.full.vertices[pmap])[1]
    err = geodesic_errors(pair.full.vertices, pair.full.faces, pmap, pair.corr.nearest_vertex(),
                          max_sources=samples, seed=0)
    return {"iou": s["iou"], "precision": s["precision"], "recall": s["recall"],
            "geodesic_error": float(np.mean(err)), "seconds": float(res.seconds["total"]),
            "stage_seconds": {k: round(float(v), 3) for k, v in res.seconds.items() if k != "total"},
            "n_full": int(res.full.n_verts), "n_part": int(res.part.n_verts), "notes": list(res.notes)}


def p2p_scored(res, shapes, gts) -> dict:
    """A partial-to-partial result on the given parts ``shapes`` or on their
    subdivisions, scored on the given vertices against the overlaps ``gts`` as the CP2P
    bench scores it (the mean over the two shapes of the area-weighted scores)."""
    from partialmatch.mesh import vertex_areas
    from partialmatch.p2p import _scores

    regions = tuple(r[:m.n_verts] for r, m in zip(res.regions, shapes))
    s = _scores(regions, gts, tuple(vertex_areas(m.vertices, m.faces) for m in shapes))
    return {"iou": s["iou"], "precision": s["precision"], "recall": s["recall"],
            "seconds": float(res.seconds["total"]),
            "stage_seconds": {k: round(float(v), 3) for k, v in res.seconds.items() if k != "total"},
            "n_full": int(res.shapes[0].n_verts), "n_part": int(res.shapes[1].n_verts), "notes": list(res.notes)}


def cuts_rows(args, names: list[str], caps: dict):
    """Each partial-to-full row of ``names`` (SHREC'16 CUTS pairs), as it is matched."""
    from partialmatch.bench import checkpoint_for_pair, weights_id
    from partialmatch.datasets import load_pairs
    from partialmatch.matching import PartialMatcher
    from partialmatch.training import default_split_path, read_split

    split, matchers, ids = read_split(default_split_path()), {}, {}
    for pair in load_pairs("shrec16-cuts", args.data_dir, names=names) if names else []:
        ckpt = checkpoint_for_pair("shrec16-cuts", pair.name, None, split)
        t = time.perf_counter()
        full, part = subdivided(pair.full, args.subdivide), subdivided(pair.part, args.subdivide)
        row = {"name": pair.name, "checkpoint": ckpt, "weights": weights_id(ckpt, ids),
               "subdivide_seconds": time.perf_counter() - t, "variants": {}}
        for v, cap in caps.items():
            if (ckpt, cap) not in matchers:
                matchers[ckpt, cap] = PartialMatcher.from_pretrained(ckpt, max_verts=cap)
            # the given pair (at most 12,349 vertices) with the default, as the bench matches it
            res = matchers[ckpt, cap].match(*((pair.full, pair.part) if v == "given" else (full, part)),
                                            normalize=False)
            row["variants"][v] = scored(res, pair, args.geodesic_samples)
        yield row


def p2p_rows(args, names: list[str], caps: dict):
    """Each partial-to-partial row of ``names`` (``"A B"``, CP2P pairs), as it is matched."""
    from partialmatch.bench import weights_id
    from partialmatch.p2p import P2PMatcher, ShapeStore, _checkpoint_for, _features, gt_overlap
    from partialmatch.training import default_split_path, read_split

    store, split, matchers, ids = ShapeStore(args.data_dir), read_split(default_split_path()), {}, {}
    for name in names:
        a, b = name.split()
        ckpt = _checkpoint_for(a, b, None, split, "cuts")
        shapes, gts = (store.get(a).part, store.get(b).part), gt_overlap(store, a, b)
        t = time.perf_counter()
        big = tuple(subdivided(m, args.subdivide) for m in shapes)
        row = {"name": name, "checkpoint": ckpt, "weights": weights_id(ckpt, ids),
               "subdivide_seconds": time.perf_counter() - t, "variants": {}}
        for v, cap in caps.items():
            if (ckpt, cap) not in matchers:
                matchers[ckpt, cap] = P2PMatcher(_features("network", ckpt), max_verts=cap)
            res = matchers[ckpt, cap].match(*(shapes if v == "given" else big), normalize=False)
            row["variants"][v] = p2p_scored(res, shapes, gts)
        store.keep_only({a, b})
        yield row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--p2p", action="store_true", help="partial-to-partial: CP2P test pairs (default: CUTS pairs)")
    ap.add_argument("--stride", type=int, default=5, help="every K-th pair (default 5: 24 CUTS pairs, 12 CP2P pairs)")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--subdivide", type=int, default=2, help="1-to-4 subdivisions of both shapes (default 2)")
    ap.add_argument("--max-verts", type=int, default=None, help="the large variant's max_verts (default the matcher's)")
    ap.add_argument("--as-given", action="store_true", help="also match the subdivided pair with max_verts=None")
    ap.add_argument("--geodesic-samples", type=int, default=200)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    import torch
    from tqdm import tqdm

    from partialmatch.bench import append_row, finished_rows, run_settings, write_result
    from partialmatch.datasets import list_pairs
    from partialmatch.matching import DEFAULT_MAX_VERTS
    from partialmatch.p2p import default_pair_list, read_pair_list

    torch.set_num_threads(args.threads)
    variants = VARIANTS if args.as_given else VARIANTS[:2]
    limit = args.max_verts or DEFAULT_MAX_VERTS
    caps = {v: {"given": DEFAULT_MAX_VERTS, "large": limit, "large-as-given": None}[v] for v in variants}
    settings = run_settings(subdivide=args.subdivide, variants=list(variants), max_verts=limit,
                            geodesic_samples=args.geodesic_samples, **({"p2p": True} if args.p2p else {}))
    every = [f"{a} {b}" for a, b in read_pair_list(default_pair_list("test"))] if args.p2p \
        else list_pairs("shrec16-cuts", args.data_dir)
    names = every[::max(args.stride, 1)][:args.limit]
    partial, done = finished_rows(args.json, True, lambda s: print(s, file=sys.stderr), settings)
    todo = [n for n in names if n not in done]
    make = p2p_rows if args.p2p else cuts_rows
    for row in tqdm(make(args, todo, caps), total=len(todo), desc="large pairs", unit="pair", file=sys.stderr):
        done[row["name"]] = row
        append_row(partial, row, settings)
    rows = [done[n] for n in names]
    keys = ("iou", "precision", "recall", "seconds", "n_full", "n_part") + (() if args.p2p else ("geodesic_error",))
    means = {v: {k: float(np.mean([r["variants"][v][k] for r in rows])) for k in keys} for v in variants}
    what = "CP2P test pairs, both parts" if args.p2p else "SHREC'16 CUTS pairs, both shapes"
    print(f"{len(rows)} {what} subdivided {args.subdivide}x (max_verts {limit}); {args.threads} thread(s)")
    sizes = ("shape 1", "shape 2") if args.p2p else ("full verts", "part verts")
    print(f"{'variant':<16}{'IoU':>7}{'P':>7}{'R':>7}{'geo. err':>10}{'s/pair':>9}{sizes[0]:>12}{sizes[1]:>12}")
    for v, m in means.items():
        err = f"{m['geodesic_error']:10.4f}" if "geodesic_error" in m else f"{'-':>10}"
        print(f"{v:<16}{m['iou']:7.3f}{m['precision']:7.3f}{m['recall']:7.3f}{err}"
              f"{m['seconds']:9.1f}{m['n_full']:12.0f}{m['n_part']:12.0f}")
        stages = {k: np.mean([r["variants"][v]["stage_seconds"].get(k, 0.0) for r in rows])
                  for k in rows[0]["variants"][v]["stage_seconds"]}
        print(f"{'':<16}seconds by stage: " + ", ".join(f"{k} {s:.2f}" for k, s in stages.items()))
        count = {what: sum(any(n.startswith(what) for n in r["variants"][v]["notes"]) for r in rows)
                 for what in ("orientation search", "low confidence")}
        print(f"{'':<16}pairs searched {count['orientation search']}, warned of low confidence {count['low confidence']}")
    d = np.array([r["variants"]["large"]["iou"] - r["variants"]["given"]["iou"] for r in rows])
    print(f"large - given, per pair: mean {d.mean():+.4f}, min {d.min():+.3f}, max {d.max():+.3f}")
    if args.json:
        write_result(args.json, {"command": "python benchmarks/large_pairs.py " + " ".join(
            argv if argv is not None else sys.argv[1:]), "settings": settings, "n_pairs": len(rows),
            "means": means, "pairs": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
