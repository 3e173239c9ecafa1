"""Choose how many competing consistent sets the anchors' filter weighs
(``ConsistencyConfig(candidates=...)``) on pairs that are no model's test pairs.

The filter keeps the anchors that agree with the dominant near-isometric set of 64
farthest-point samples of them. That weighs the anchors' extent, not their number, and
on some CUTS pairs a wrong set spread wide wins (docs/status.md, failure analysis). With
``candidates`` C > 1 the filter finds C sets (each the dominant set of the samples that
no earlier set keeps) and keeps the one that keeps the most anchors. The default
pipeline is run once per pair and value of C (every other setting as shipped):

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_filter_candidates.py --dataset faust-cuts \\
        --checkpoint cuts-fold0 --limit 40 --json docs/results/tune_filter_candidates_faust_fold0.json
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_filter_candidates.py --dataset shrec16-cuts \\
        --checkpoint cuts-fold0 --train-of-fold 0 --limit 40 --json docs/results/tune_filter_candidates_cutstrain_fold0.json

Prints, per C, the mean IoU, the share of the kept anchors that are right (the
partner's true image within 0.1 sqrt(area) of the anchor) and the pairs that changed.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

CANDIDATES = (1, 2, 3)


def pair_row(matcher, pair, candidates) -> dict:
    """``{"name", "iou": {C: IoU}, "right": {C: share of kept anchors right}}`` of one pair."""
    from partialmatch.metrics import anchor_accuracy, region_scores

    prep = matcher.prepare(pair.full, pair.part, normalize=pair.norm is None)
    gt, areas = pair.gt_region(), pair.full_areas
    row = {"name": pair.name, "iou": {}, "right": {}}
    for c in candidates:
        cc = replace(matcher.consistency_config, candidates=c)
        res = matcher.match_prepared(prep, consistency=cc)
        kept, _ = prep.anchors(matcher.anchor_config, cc)
        row["iou"][str(c)] = region_scores(res.region, gt, areas)["iou"]
        idx = np.flatnonzero(kept.mask)
        row["right"][str(c)] = anchor_accuracy(prep.full.vertices, idx, kept.partner[idx], pair.corr.nearest_vertex())
    return row


def main(argv=None) -> int:
    from partialmatch.bench import tuning_parser, tuning_rows, write_result
    from partialmatch.matching import PartialMatcher

    ap = tuning_parser(__doc__)
    ap.add_argument("--candidates", default=",".join(map(str, CANDIDATES)))
    args = ap.parse_args(argv)

    cands = [int(c) for c in args.candidates.split(",")]
    matcher = PartialMatcher.from_pretrained(args.checkpoint, region_scale=1.1,   # as measured, before the level-set
                                             orientation=None)                   # region and the orientation gate
    rows = tuning_rows(args, matcher, lambda m, pair: pair_row(m, pair, cands))
    iou = np.array([[r["iou"][str(c)] for c in cands] for r in rows])
    right = np.array([[r["right"][str(c)] for c in cands] for r in rows])
    print(f"{args.dataset}, {args.checkpoint}, {len(rows)} pairs" +
          (f" (training shapes of fold {args.train_of_fold})" if args.train_of_fold is not None else ""))
    print(f"{'candidates':>10} {'IoU':>7} {'right':>7} {'gained>0.05':>12} {'lost>0.05':>10}")
    for j, c in enumerate(cands):
        d = iou[:, j] - iou[:, 0]
        print(f"{c:>10} {iou[:, j].mean():>7.3f} {np.nanmean(right[:, j]):>7.3f} "
              f"{int((d > 0.05).sum()):>12} {int((d < -0.05).sum()):>10}")
    if args.json:
        out = {"dataset": args.dataset, "checkpoint": args.checkpoint, "train_of_fold": args.train_of_fold,
               "candidates": cands, "mean_iou": dict(zip(map(str, cands), iou.mean(0).tolist())),
               "mean_right": dict(zip(map(str, cands), np.nanmean(right, 0).tolist())), "pairs": rows}
        write_result(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
