"""The orientation search's spreading in float32 (stop 32), on pairs that are no model's
test pairs: a rule written before its rows.

Stop 30 made the partial-to-full spreading's nearest-signature search float32
(:attr:`partialmatch.anchors.SpreadConfig.precision`, ``benchmarks/tune_rounds.py``)
but left the orientation search's own spreading (:attr:`OrientationSearch.spread`, 32
landmarks in two rounds) in float64, because that rule's sets hardly exercised it. That
spreading only ranks the candidate orientations of a searched part by their map's
distortion; float32 can change which candidate wins, and nothing else. On a searched
CUTS pair it is the largest step after the feature passes (``cuts_cat_shape_5``,
profiled: the candidates' distortions took 3.4 s of 14 s, 2.4 s of that the
nearest-signature search).

**Rows.** Each fold model's *training* pairs (never its test pairs), as stored and, for
the lowest-numbered training shape of each class, turned by the seeded random rotation
of ``benchmarks/orientation_rescore.py`` (seed 0): the rows of that script's second rule,
which chose the search's ranking. Only the rows the gate searches count (on the others
both variants run the same code). Each searched row's candidate orientations are found
once; each variant ranks them with the search's spreading in its precision (each with
its own graph distances, so that its ``rank_seconds`` count its Dijkstra rows), and the
part in the orientation it picks goes through the default pipeline (a pick both agree
on is matched once)::

    for F in 0 1 2; do
        OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_search_precision.py --checkpoint cuts-fold$F \\
            --json docs/results/tune_search_precision_fold$F.json
    done
    .venv/bin/python benchmarks/tune_search_precision.py --verdict docs/results/tune_search_precision_fold*.json

**The rule**, committed before any row: a change for speed alone must cost next to
nothing. ``f32`` replaces ``f64`` (the default) if, over the searched rows, its mean IoU
is no more than 0.001 below ``f64``'s on the three folds' rows pooled and no more than
0.005 below on any one fold's rows; otherwise ``f64`` stays. If ``f32`` passes, the
held-out benchmarks (CUTS, HOLES, PFARM) are run once with it and the interleaved timing
says what it saves.

**Verdict** (stop 32, docs/status.md "New in stop 32"): ``f32``. No pick changed on the 75
searched rows (mean IoU 0.6915 for both); ranking took 3.92 s against 4.80 s. Held out:
CUTS 0.8174 → 0.8169 (one pick at the margin moved), HOLES and PFARM unchanged; 5.73 s
per CUTS pair against 5.96 s, interleaved (``ab_timing.py --variants stop31``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

VARIANTS = ("f64", "f32")
DEFAULT = "f64"
POOLED_TOLERANCE, FOLD_LOSS = 0.001, 0.005


def rule(per_fold: dict[str, list[float]], pooled: dict[str, float]) -> str:
    """``f32`` if its pooled mean is within :data:`POOLED_TOLERANCE` of ``f64``'s and each
    fold's within :data:`FOLD_LOSS`, else ``f64``."""
    from rules import costs_next_to_nothing

    ok = costs_next_to_nothing(pooled["f32"], pooled["f64"], per_fold["f32"], per_fold["f64"],
                               POOLED_TOLERANCE, FOLD_LOSS)
    return "f32" if ok else DEFAULT


def print_verdict(paths: list[str]) -> str:
    rows_by_fold = [json.loads(Path(p).read_text()) for p in paths]
    per_fold = {v: [] for v in VARIANTS}
    pooled_rows = []
    print(f"{'set':<40} {'rows':>5} " + " ".join(f"{v:>8}" for v in VARIANTS) + f" {'picks differ':>13}"
          + " " + " ".join(f"{'s ' + v:>8}" for v in VARIANTS))
    for path, d in zip(paths, rows_by_fold):
        rows = d["rows"]
        pooled_rows += rows
        for v in VARIANTS:
            per_fold[v].append(float(np.mean([r["iou"][v] for r in rows])))
        differ = sum(r["pick"]["f64"] != r["pick"]["f32"] for r in rows)
        secs = [float(np.mean([r["rank_seconds"][v] for r in rows])) for v in VARIANTS]
        print(f"{d['checkpoint'] + ' training pairs':<40} {len(rows):>5} "
              + " ".join(f"{per_fold[v][-1]:>8.4f}" for v in VARIANTS) + f" {differ:>13}"
              + " " + " ".join(f"{s:>8.2f}" for s in secs))
    pooled = {v: float(np.mean([r["iou"][v] for r in pooled_rows])) for v in VARIANTS}
    secs = [float(np.mean([r["rank_seconds"][v] for r in pooled_rows])) for v in VARIANTS]
    print(f"{'pooled':<40} {len(pooled_rows):>5} " + " ".join(f"{pooled[v]:>8.4f}" for v in VARIANTS)
          + f" {sum(r['pick']['f64'] != r['pick']['f32'] for r in pooled_rows):>13}"
          + " " + " ".join(f"{s:>8.2f}" for s in secs))
    pick = rule(per_fold, pooled)
    print(f"verdict: {pick} (f32 must be within {POOLED_TOLERANCE} of f64 pooled and {FOLD_LOSS} on each fold; "
          "rank_seconds: the candidates' distortions, one thread, the machine shared)")
    return pick


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", help="a fold checkpoint (its training pairs)")
    ap.add_argument("--rotated-per-class", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0, help="the random rotations (orientation_rescore.training_turns)")
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--limit", type=int, default=None, help="only the first N training pairs (a smoke run)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--verdict", nargs="+", default=None, help="the three folds' JSON files")
    args = ap.parse_args(argv)
    if args.verdict:
        print_verdict(args.verdict)
        return 0
    if not (args.checkpoint and args.json):
        ap.error("--checkpoint and --json are needed (or --verdict)")
    import torch
    from tqdm import tqdm

    from orientation_rescore import training_turns
    from partialmatch.anchors import pair_distances
    from partialmatch.bench import append_row, finished_rows
    from partialmatch.datasets import load_pairs
    from partialmatch.matching import DEFAULT_ORIENTATION, PartialMatcher, Prepared, orientation_candidates
    from partialmatch.mesh import normalize_pair, rotated_about_centroid
    from partialmatch.metrics import region_scores
    from partialmatch.training import load_fold_checkpoint, trained_on

    torch.set_num_threads(args.threads)
    _, state = load_fold_checkpoint(args.checkpoint)
    names = trained_on(state)[:args.limit]
    rotate = set(trained_on(state, args.rotated_per_class))
    turn = training_turns(trained_on(state), args.seed)
    search = {v: DEFAULT_ORIENTATION.with_spread_precision(p) for v, p in (("f64", "float64"), ("f32", "float32"))}
    m0 = PartialMatcher.from_pretrained(args.checkpoint, orientation=search[DEFAULT])
    matchers = {v: m0 if v == DEFAULT else PartialMatcher(m0.features, orientation=search[v]) for v in VARIANTS}
    settings = {"checkpoint": args.checkpoint, "rotated_per_class": args.rotated_per_class, "seed": args.seed,
                "search": {v: repr(search[v]) for v in VARIANTS}}
    partial, finished = finished_rows(args.json, True, settings=settings, key=lambda r: (r["name"], r["variant"]))
    rows, done = list(finished.values()), set(finished)
    for pair in tqdm(load_pairs("shrec16-cuts", args.data_dir, names=names), total=len(names), desc="pairs"):
        kinds = [k for k in (("stored", "rotated") if pair.name in rotate else ("stored",))
                 if (pair.name, k) not in done]
        gt, areas = pair.gt_region(), pair.full_areas
        for kind in kinds:
            part = pair.part if kind == "stored" else rotated_about_centroid(pair.part, turn[pair.name])
            full, part, _ = normalize_pair(pair.full, part) if pair.norm is None else (pair.full, part, None)
            ops_f, ops_p = m0.operators(full), m0.operators(part)
            F_f = m0.features(full, ops_f)
            cfg = DEFAULT_ORIENTATION
            scores, cands = orientation_candidates(m0.features, full, part, ops_p, F_f, cfg, top=cfg.top)
            row = {"name": pair.name, "variant": kind, "searched": len(cands) > 1}
            if row["searched"]:
                row.update(pick={}, iou={}, rank_seconds={})
                results: dict[int, float] = {}
                for v in VARIANTS:            # each its own graph distances, so neither times the other's
                    dist = pair_distances(full, part)
                    preps = [Prepared(full, part, ops_f, ops_p, F_f, F, {}, similarity=st, distances=dist)
                             for _, F, st in cands]
                    t = time.perf_counter()
                    choice, _ = matchers[v]._pick_orientation(scores, [c[0] for c in cands], preps)
                    row["rank_seconds"][v] = time.perf_counter() - t
                    j = cands[choice][0]
                    if j not in results:           # the default pipeline on the picked orientation
                        res = m0.match_prepared(preps[choice])
                        results[j] = region_scores(res.region, gt, areas)["iou"]
                    row["pick"][v], row["iou"][v] = int(j), float(results[j])
            append_row(partial, row, settings)
            rows.append(row)
    searched = [r for r in rows if r["searched"]]
    out = {"dataset": "shrec16-cuts", "checkpoint": args.checkpoint, "settings": settings,
           "pairs": [f"{r['name']} {r['variant']}" for r in searched],
           "mean_iou": {v: float(np.mean([r["iou"][v] for r in searched])) if searched else float("nan")
                        for v in VARIANTS},
           "rows": searched, "not_searched": [f"{r['name']} {r['variant']}" for r in rows if not r["searched"]]}
    Path(args.json).write_text(json.dumps(out, indent=1))
    print(f"{args.checkpoint}: {len(searched)} searched rows of {len(rows)}; mean IoU "
          + ", ".join(f"{v} {out['mean_iou'][v]:.4f}" for v in VARIANTS))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    from partialmatch.errors import run_script
    run_script(main)
