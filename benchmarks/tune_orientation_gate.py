"""Choose the gate of the orientation search (``OrientationSearch.gate``) on pairs that
are no CUTS model's test pairs.

A part in the full shape's frame finds many mutual nearest-neighbour pairs on it; a
part lying in another frame (a body on its back, a scan) finds few. The gated search
tries the other 23 orientations only when the part as given scores below the gate.
For each pair, as stored and turned by a seeded uniformly random rotation about its
centroid, this computes once: the score of every orientation, the IoU of the default
pipeline with the part's features as given and with those of the best orientation.
Any gate's outcome follows from these (the best orientation where the score as given
is below the gate, else as given), so one run prints the whole table:

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_orientation_gate.py --checkpoint cuts-fold0 \\
        --json docs/results/tune_orientation_gate_faust_fold0.json

``--dataset faust-cuts --limit 40`` (the default) is the FAUST validation pairs, which
no CUTS model has seen. Rows are appended to ``JSON.partial.jsonl`` as they finish, and
a rerun resumes from them. ``--search default`` measures the default's search (the part
as given and the 4 orientations with the most mutual pairs through the anchors, turned
only at half the map distortion) instead of the first one's pick:

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_orientation_gate.py --checkpoint cuts-fold0 \
        --search default --json docs/results/tune_orientation_gate_faust_fold0_default.json

``--gate-score region`` prints the table of a gate on the
mutual pairs per full vertex expected in the part's region instead (invariant to the
part's own meshing) from the same rows:

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_orientation_gate.py --checkpoint cuts-fold0 \
        --json docs/results/tune_orientation_gate_faust_fold0.json --gate-score region \
        --out docs/results/tune_orientation_gate_faust_fold0_region.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

GATES = (0.0, 0.005, 0.01, 0.015, 0.02, 0.025, 0.03, 0.04, 0.05, 0.075, 0.1, float("inf"))


def gated(rows: list[dict], gate: float, factor: dict[str, float] | None = None) -> tuple[float, float]:
    """Mean IoU of ``rows`` under ``gate`` and the fraction of them that it searches; the
    score as given is multiplied by ``factor[name]`` where given."""
    searched = np.array([r["score_given"] * (factor[r["name"]] if factor else 1.0) < gate for r in rows])
    iou = np.where(searched, [r["iou_best"] for r in rows], [r["iou_given"] for r in rows])
    return float(iou.mean()), float(searched.mean())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", default="faust-cuts")
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--limit", type=int, default=40, help="the first N pairs (faust-cuts: 40 = the validation pairs)")
    ap.add_argument("--seed", type=int, default=0, help="the random rotations")
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", required=True, help="the rows (resumed from JSON.partial.jsonl) and the table")
    ap.add_argument("--out", default=None, help="write the table here instead of --json")
    ap.add_argument("--search", choices=["mutual", "default"], default="mutual",
                    help="the search whose outcome is measured: the most mutual pairs of the 24 orientations "
                         "(the first search, as measured), or the default's (the part as given and the 4 best "
                         "by mutual pairs through the anchors, turned only at half the map distortion)")
    ap.add_argument("--gate-score", choices=["part", "region"], default="part",
                    help="what the gate compares: the fraction of the part's vertices in mutual pairs (the "
                         "default's), or the mutual pairs per full vertex expected in the region, n_full × "
                         "area_part / area_full (the same for a part meshed 4× denser; table only)")
    args = ap.parse_args(argv)

    import torch
    from scipy.spatial.transform import Rotation
    from tqdm import tqdm

    from partialmatch.bench import append_row, finished_rows
    from partialmatch.datasets import list_pairs, load_pairs
    from partialmatch.matching import (NetworkFeatures, OrientationSearch, PartialMatcher, Prepared, mutual_fraction,
                                       orientation_option, search_orientation)
    from partialmatch.mesh import rotated_about_centroid, total_area
    from partialmatch.metrics import region_scores

    torch.set_num_threads(args.threads)
    names = list_pairs(args.dataset, args.data_dir)[: args.limit]
    matcher = PartialMatcher(NetworkFeatures(args.checkpoint), orientation=None)   # features given below
    searcher = (None if args.search == "mutual" else
                PartialMatcher(matcher.features, orientation=orientation_option("always")))
    settings = {"dataset": args.dataset, "checkpoint": args.checkpoint, "seed": args.seed, "search": args.search}
    partial, finished = finished_rows(args.json, True, settings=settings, key=lambda r: (r["name"], r["variant"]))
    rows, done = list(finished.values()), set(finished)
    rng = np.random.default_rng(args.seed)
    rotations = {n: Rotation.random(random_state=int(rng.integers(2 ** 31))).as_matrix() for n in names}
    density = {}      # partial vertices per full vertex expected in the region: the "region" gate's factor
    for pair in tqdm(load_pairs(args.dataset, args.data_dir, names=names), total=len(names), desc="pairs"):
        gt, areas, full = pair.gt_region(), pair.full_areas, pair.full
        density[pair.name] = pair.part.n_verts * total_area(full) / (full.n_verts * total_area(pair.part))
        if all((pair.name, v) in done for v in ("stored", "rotated")):
            continue
        ops_f = matcher.operators(full)
        F_full = matcher.features(full, ops_f)
        for variant in ("stored", "rotated"):
            if (pair.name, variant) in done:
                continue
            part = pair.part if variant == "stored" else rotated_about_centroid(pair.part, rotations[pair.name])
            ops_p = matcher.operators(part)
            if searcher is None:      # the first search: the most mutual pairs of all 24
                best, F_best, scores, _ = search_orientation(matcher.features, full, part, ops_p, F_full,
                                                             OrientationSearch())
                score_given, score_best = scores[0], scores[best]
            else:                     # the pick's similarity pass and anchors are reused below
                found = searcher.prepare(full, part, normalize=False)
                best, F_best = found.orientation, found.F_part
                score_best = mutual_fraction(F_full, F_best, stats=found.similarity)
            F_given = F_best if best == 0 else matcher.features(part, ops_p)   # rotation 0 is the part as given
            if searcher is not None:
                score_given = score_best if best == 0 else mutual_fraction(F_full, F_given)

            def iou(F_part, prepared=None):
                prepared = prepared or Prepared(full, part, ops_f, ops_p, F_full, F_part, {})
                return region_scores(matcher.match_prepared(prepared).region, gt, areas)["iou"]

            i_best = iou(F_best, found if searcher is not None else None)
            row = {"name": pair.name, "variant": variant, "best": int(best), "score_given": float(score_given),
                   "score_best": float(score_best), "iou_given": i_best if best == 0 else iou(F_given),
                   "iou_best": i_best}
            rows.append(row)
            append_row(partial, row, settings)

    table = []
    for gate in GATES:
        entry = {"gate": gate if np.isfinite(gate) else None}     # None: always search
        for variant in ("stored", "rotated"):
            sel = [r for r in rows if r["variant"] == variant]
            entry[f"iou_{variant}"], entry[f"searched_{variant}"] = gated(
                sel, gate, density if args.gate_score == "region" else None)
        table.append(entry)
    print(f"{len(rows) // 2} pairs of {args.dataset} with {args.checkpoint}, default pipeline; mean IoU by gate")
    print(f"{'gate':>6} | {'stored':>7} {'searched':>8} | {'rotated':>7} {'searched':>8}")
    for e in table:
        gate = "always" if e["gate"] is None else f"{e['gate']:.3f}"
        print(f"{gate:>6} | {e['iou_stored']:>7.3f} {e['searched_stored']:>8.0%} | "
              f"{e['iou_rotated']:>7.3f} {e['searched_rotated']:>8.0%}")
    scores = np.array([r["score_given"] * (density[r["name"]] if args.gate_score == "region" else 1.0)
                       for r in rows if r["variant"] == "stored"])
    print("score as given, stored pairs: percentiles 5/10/25/50 "
          + " / ".join(f"{v:.4f}" for v in np.percentile(scores, [5, 10, 25, 50])))
    out = args.out or args.json
    Path(out).write_text(json.dumps({"dataset": args.dataset, "checkpoint": args.checkpoint, "seed": args.seed,
                                     "limit": args.limit, "gate_score": args.gate_score, "search": args.search,
                                     "table": table,
                                     "pairs": rows, "density": density}, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    from partialmatch.errors import run_script

    run_script(main)
