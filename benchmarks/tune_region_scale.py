"""Choose the region's area (``PartialMatcher(region_scale=...)``) on pairs that are no
model's test pairs.

The default pipeline is run once per pair with ``region_scale=1`` (the region has the
part's area); its field is then cut at ``s ×`` the part's area for every ``s`` of
``--scales``, and at its own level set ``h(f) ≥ ½`` held within each ``(low, high)`` of
:data:`BOUNDS` × the part's area, both as the matcher cuts
(:func:`partialmatch.fields.level_region`; a fixed ``s`` is the bounds ``(s, s)``); the
fit itself does not depend on either. Each region is scored against the ground truth.

Two kinds of pairs (docs/fields.md, "The region's area"):

    # the FAUST validation pairs, which no CUTS model has seen
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_region_scale.py --dataset faust-cuts \
        --checkpoint cuts-fold0 --limit 40 --json docs/results/tune_region_scale_faust_fold0.json
    # CUTS training pairs of a fold model: every other shape not in its held-out fold
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_region_scale.py --dataset shrec16-cuts \
        --checkpoint cuts-fold0 --train-of-fold 0 --limit 40 --json docs/results/tune_region_scale_cutstrain_fold0.json

Prints the mean IoU per scale (and for the pairs above / below IoU 0.8 at scale 1) and
per pair of bounds.
"""

from __future__ import annotations


import numpy as np

SCALES = (0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.5)
#: (low, high): the field's level set held within low..high × the part's area
BOUNDS = ((1.0, 1.2), (1.0, 1.3), (1.0, 1.4), (1.0, 1.5), (1.0, 2.0), (0.9, 1.5), (1.05, 1.5), (1.1, 1.5),
          (0.5, 3.0))


def bounds_label(lo: float, hi: float) -> str:
    return f"{lo:g}-{hi:g}"


def scale_ious(matcher, pair, scales, bounds=BOUNDS) -> dict:
    """``{"name", "iou": {scale: IoU}, "level": level-set area / part area,
    "iou_bounds": {"lo-hi": IoU}}`` of one pair: one fit, cut at each fixed scale and
    at the level set held within each of ``bounds``."""
    from partialmatch.fields import level_region, level_set_area
    from partialmatch.metrics import region_scores

    prep = matcher.prepare(pair.full, pair.part, normalize=pair.norm is None)
    res = matcher.match_prepared(prep)           # region_scale=1: the field cut at the part's area
    gt, areas = pair.gt_region(), pair.full_areas
    fc, target = matcher.field_config, res.target_area * areas.sum()

    def within(lo: float, hi: float) -> np.ndarray:   # as the matcher cuts at region_scale (lo, hi); s is (s, s)
        return level_region(res.probabilities, areas, fc, lo * target, hi * target)

    return {"name": pair.name,
            "iou": {str(s): region_scores(within(s, s), gt, areas)["iou"] for s in scales},
            "iou_at_1": region_scores(res.region, gt, areas)["iou"],
            "level": level_set_area(res.probabilities, areas, fc) / target,
            "iou_bounds": {bounds_label(lo, hi): region_scores(within(lo, hi), gt, areas)["iou"]
                           for lo, hi in bounds}}


def main(argv=None) -> int:
    from partialmatch.bench import tuning_parser, tuning_rows, write_result
    from partialmatch.matching import PartialMatcher

    ap = tuning_parser(__doc__)
    ap.add_argument("--scales", default=",".join(map(str, SCALES)))
    args = ap.parse_args(argv)

    scales = [float(s) for s in args.scales.split(",")]
    matcher = PartialMatcher.from_pretrained(args.checkpoint, region_scale=1.0, orientation=None)
    rows = tuning_rows(args, matcher, lambda m, pair: scale_ious(m, pair, scales))
    iou = np.array([[r["iou"][str(s)] for s in scales] for r in rows])
    good = iou[:, scales.index(1.0)] >= 0.8 if 1.0 in scales else np.zeros(len(rows), bool)
    means = {"all": iou.mean(0), "iou>=0.8 at 1": iou[good].mean(0) if good.any() else None,
             "iou<0.8 at 1": iou[~good].mean(0) if (~good).any() else None}
    print(f"{args.dataset}, {args.checkpoint}, {len(rows)} pairs" +
          (f" (training shapes of fold {args.train_of_fold})" if args.train_of_fold is not None else ""))
    print(f"{'pairs':<16}{'n':>4} " + " ".join(f"{s:>6.2f}" for s in scales))
    for k, v in means.items():
        if v is not None:
            n = len(rows) if k == "all" else int(good.sum() if ">=" in k else (~good).sum())
            print(f"{k:<16}{n:>4} " + " ".join(f"{x:>6.3f}" for x in v))
    labels = [bounds_label(lo, hi) for lo, hi in BOUNDS]
    mean_bounds = {k: float(np.mean([r["iou_bounds"][k] for r in rows])) for k in labels}
    print("the level set held within low-high × the part's area: " +
          ", ".join(f"{k} {v:.3f}" for k, v in mean_bounds.items()))
    if args.json:
        out = {"dataset": args.dataset, "checkpoint": args.checkpoint, "train_of_fold": args.train_of_fold,
               "scales": scales, "mean_iou": dict(zip(map(str, scales), means["all"].tolist())),
               "mean_iou_bounds": mean_bounds, "pairs": rows}
        write_result(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
