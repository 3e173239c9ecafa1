"""Area of the ground-truth region on the full shape relative to the partial shape's area.

For every pair: ``ratio = area(GT region on full) / area(partial)`` after pair
normalisation (full area 1), with the GT region from
:func:`partialmatch.correspondence.gt_region` ("geometric", tol = 0.5 x mean edge
length of the full shape, and "image"). A ratio near 1 means the region covers what
the partial shape covers. Also reported ("transported"): the area of the partial
surface mapped through the ground truth (no tolerance), divided by the partial
area: how much the ground-truth map itself stretches area. Prints a table (mean/median/min/max per data set and
method) and writes ``<out>/gt_region_area.json``.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/gt_region_area.py --out out/
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from partialmatch.datasets import list_pairs, load_pairs
from partialmatch.mesh import face_areas, total_area

DATASETS = ("shrec16-cuts", "shrec16-holes", "pfarm")
METHODS = ("geometric", "image")
COLUMNS = METHODS + ("transported",)


def transported_area(pair) -> float:
    """Area of the partial surface mapped onto the full shape (triangles through the
    corresponding points of fully matched partial triangles)."""
    P = pair.corr.points(pair.full.vertices)
    F = pair.part.faces[pair.corr.matched[pair.part.faces].all(axis=1)]
    return float(face_areas(P, F).sum())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-dir", default=None, help="data root (default: $PARTIAL_DATA_DIR or ../shared/data)")
    ap.add_argument("--out", default="out", help="output folder for gt_region_area.json (default out/)")
    ap.add_argument("--datasets", nargs="+", default=list(DATASETS), choices=DATASETS)
    ap.add_argument("--limit", type=int, default=None, help="at most this many pairs per data set")
    args = ap.parse_args(argv)

    per_pair, summary = {}, {}
    for ds in args.datasets:
        n = len(list_pairs(ds, args.data_dir)) if args.limit is None else min(args.limit, len(list_pairs(ds, args.data_dir)))
        rows = []
        t_geo = []
        for pair in tqdm(load_pairs(ds, args.data_dir, limit=args.limit), total=n, desc=ds, file=sys.stderr):
            a_part = total_area(pair.part)
            row = {"name": pair.name, "n_full": pair.full.n_verts, "n_part": pair.part.n_verts}
            for m in METHODS:
                t = time.perf_counter()
                region = pair.gt_region(m)
                if m == "geometric":
                    t_geo.append(time.perf_counter() - t)
                row[m] = float(pair.full_areas[region].sum() / a_part)
            row["transported"] = transported_area(pair) / a_part
            rows.append(row)
        per_pair[ds] = rows
        summary[ds] = {}
        for m in COLUMNS:
            r = np.array([row[m] for row in rows])
            summary[ds][m] = {"n": len(r), "mean": float(r.mean()), "median": float(np.median(r)),
                              "min": float(r.min()), "max": float(r.max())}
        summary[ds]["geometric_seconds_max"] = float(max(t_geo))

    print(f"\n{'dataset':15s} {'method':12s} {'n':>4s} {'mean':>6s} {'median':>6s} {'min':>6s} {'max':>6s}")
    for ds, s in summary.items():
        for m in COLUMNS:
            x = s[m]
            print(f"{ds:15s} {m:12s} {x['n']:4d} {x['mean']:6.3f} {x['median']:6.3f} {x['min']:6.3f} {x['max']:6.3f}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res = {"settings": {"tol": "0.5 * mean edge length of the (normalised) full shape", "normalize": True,
                        "limit": args.limit},
           "summary": summary, "pairs": per_pair}
    (out / "gt_region_area.json").write_text(json.dumps(res, indent=1))
    print(f"wrote {out / 'gt_region_area.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
