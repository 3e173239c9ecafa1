"""The partial-to-full spreading's landmarks and rounds, rechecked with the fold models of
stop 24 (trainable diffusion times) on pairs that are no model's test pairs: a rule
written before its rows (stop 27).

Spreading (:class:`partialmatch.anchors.SpreadConfig`) places every partial vertex by
its graph distances to 32 landmark pairs, in two rounds. Both were chosen with the
92–93-epoch fold models (16 landmarks 0.837, 32 0.841; three rounds 0.855 against 0.853;
docs/anchors.md). Each pair is prepared once with the default pipeline of stop 27 (its
orientation chosen as shipped; no re-posing, which stop 28 added); every variant then
spreads, fits the field and cuts the region:

    for F in 0 1 2; do
        OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_spread.py --dataset shrec16-cuts \\
            --checkpoint cuts-fold$F --train-of-fold $F --limit 40 --json docs/results/tune_spread_cutstrain_fold$F.json
    done
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_spread.py --dataset faust-cuts \\
        --checkpoint cuts-fold0 --limit 40 --json docs/results/tune_spread_faust_fold0.json
    .venv/bin/python benchmarks/tune_spread.py --verdict docs/results/tune_spread_cutstrain_fold*.json \\
        docs/results/tune_spread_faust_fold0.json

**The rule**, committed before any of the four runs: the variant with the highest mean
over the four sets of each set's mean IoU replaces the default (32 landmarks, two
rounds) if that mean is at least 0.005 above the default's and it loses no more than
0.01 on any set; otherwise the default stays (ties go to it). The held-out CUTS pairs
are run once after the choice, only if the default changes.
"""

from __future__ import annotations

from dataclasses import replace

from rules import variants_main

#: label -> (landmarks, rounds); "32x2" is the default
VARIANTS = {"32x2": (32, 2), "16x2": (16, 2), "48x2": (48, 2), "64x2": (64, 2), "32x3": (32, 3), "64x3": (64, 3)}
DEFAULT = "32x2"
MARGIN, SET_LOSS = 0.005, 0.01


def pair_row(matcher, pair, variants: dict[str, tuple[int, int]]) -> dict:
    """``{"name", "iou": {label: IoU}}`` of one pair, prepared once."""
    from partialmatch.metrics import region_scores

    prep = matcher.prepare(pair.full, pair.part, normalize=pair.norm is None)
    gt, areas = pair.gt_region(), pair.full_areas
    base = matcher.spread_config
    row = {"name": pair.name, "iou": {}}
    for label, (landmarks, rounds) in variants.items():
        res = matcher.match_prepared(prep, spread=replace(base, landmarks=landmarks, rounds=rounds))
        row["iou"][label] = region_scores(res.region, gt, areas)["iou"]
    return row


def main(argv=None) -> int:
    # without re-posing (stop 28), as the committed rows were made
    return variants_main(argv, __doc__, VARIANTS, pair_row, DEFAULT, MARGIN, SET_LOSS, {"repose": None})


if __name__ == "__main__":
    raise SystemExit(main())
