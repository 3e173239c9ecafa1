"""A second round of test-time re-posing, and the spreading's signature search in
float32 (stop 30), on pairs that are no model's test pairs: a rule written before its rows.

Stop 28's rule (``benchmarks/tune_repose.py``) made one re-posed round the default
(``k10``). Two rounds were not among its variants; a probe on 8 CUTS training pairs
(``runs/``, not committed) gave +0.005 over one. A round costs a feature pass and an
anchor stage, about 1 s of the 4.3 s per CUTS pair (``ab_timing_stop29.json``), which
would take the default over the issue's 5 s. The largest step of the anchor stage is
the spreading's nearest-signature search (0.9 s of 3.2 s on ``cuts_cat_shape_1``, two
passes, profiled), which float32 does in about half the time
(:attr:`partialmatch.anchors.SpreadConfig.precision`); it moves some partial vertices
to a neighbour of their float64 image, so it changes results and needs a rule too.

Each pair is prepared once with the default pipeline (its orientation chosen as
shipped, the search's own spreading in float64 in every variant); each variant then
matches it:

* ``k10``: one re-posed round, the spreading in float64 (the default until stop 29);
* ``k10-f32``: the same with every pass's spreading in float32;
* ``k10x2``: two re-posed rounds, float64;
* ``k10x2-f32``: two rounds, float32.

    for F in 0 1 2; do
        OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_rounds.py --dataset shrec16-cuts \\
            --checkpoint cuts-fold$F --train-of-fold $F --limit 40 --json docs/results/tune_rounds_cutstrain_fold$F.json
    done
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_rounds.py --dataset faust-cuts \\
        --checkpoint cuts-fold0 --limit 40 --json docs/results/tune_rounds_faust_fold0.json
    .venv/bin/python benchmarks/tune_rounds.py --verdict docs/results/tune_rounds_*.json

The four sets are those of stop 28's rule (the same pairs), so ``k10``'s rows must
equal its ``k10`` rows.

**The rule**, committed before any of the four runs, in two steps:

1. *Rounds.* The variant with the highest mean over the four sets of each set's mean
   IoU replaces ``k10`` if that mean is at least 0.005 above ``k10``'s and it loses no
   more than 0.01 on any set; otherwise ``k10`` stays (ties go to it). If one wins, the
   cheapest variant (``k10-f32``, then ``k10x2-f32``, then ``k10x2``) whose mean is
   within 0.002 of the winner's and which passes the same two tests is chosen instead.
2. *Precision*, only if step 1 kept ``k10``: ``k10-f32`` replaces it if its mean is no
   more than 0.001 below ``k10``'s and it loses no more than 0.005 on any set: a
   change for speed alone must cost next to nothing.

The held-out CUTS pairs (and HOLES, PFARM) are run once after the choice, only if the
default changes, and the interleaved timing then says what it costs.

**Verdict** (stop 30, docs/anchors.md): step 1 kept ``k10`` (``k10x2-f32`` 0.0039 above
it, ``k10x2`` 0.0037); step 2 took ``k10-f32`` (0.0002 above on the mean, at most 0.0007
below on a set), the partial-to-full default since
(:attr:`~partialmatch.anchors.SpreadConfig.precision`).
"""

from __future__ import annotations

from dataclasses import replace

from rules import costs_next_to_nothing, variants_main

#: label -> (re-posed rounds, the spreading's precision)
VARIANTS = {"k10": (1, "float64"), "k10-f32": (1, "float32"), "k10x2": (2, "float64"),
            "k10x2-f32": (2, "float32")}
DEFAULT = "k10"
CHEAPEST_FIRST = ["k10", "k10-f32", "k10x2-f32", "k10x2"]
MARGIN, SET_LOSS, TOLERANCE = 0.005, 0.01, 0.002
SPEED_TOLERANCE, SPEED_SET_LOSS = 0.001, 0.005


def pair_row(matcher, pair, variants: dict) -> dict:
    """``{"name", "iou": {label: IoU}, "seconds": {label: seconds}}`` of one pair,
    prepared once (the seconds count memoised steps at their first cost)."""
    from partialmatch.matching import RePose
    from partialmatch.metrics import region_scores

    prep = matcher.prepare(pair.full, pair.part, normalize=pair.norm is None)
    gt, areas = pair.gt_region(), pair.full_areas
    row = {"name": pair.name, "iou": {}, "seconds": {}}
    for label, (rounds, precision) in variants.items():
        res = matcher.match_prepared(prep, repose=replace(matcher.repose, rounds=rounds),
                                     spread=replace(matcher.spread_config, precision=precision))
        row["iou"][label] = region_scores(res.region, gt, areas)["iou"]
        row["seconds"][label] = res.seconds["total"]
    return row


def speed_step(per_set: dict[str, list[float]]) -> str:
    """Step 2 (k10-f32 if within 0.001 of k10 on the mean and 0.005 on every set).

    ``k10-f32`` if it is within :data:`SPEED_TOLERANCE` of ``k10`` on the mean and
    :data:`SPEED_SET_LOSS` on every set, else ``k10``."""
    base, fast = per_set[DEFAULT], per_set["k10-f32"]
    ok = costs_next_to_nothing(sum(fast) / len(fast), sum(base) / len(base), fast, base,
                               SPEED_TOLERANCE, SPEED_SET_LOSS)
    return "k10-f32" if ok else DEFAULT


def main(argv=None) -> int:
    return variants_main(argv, __doc__, VARIANTS, pair_row, DEFAULT, MARGIN, SET_LOSS,
                         cheapest_first=CHEAPEST_FIRST, tolerance=TOLERANCE, second_step=speed_step)


if __name__ == "__main__":
    raise SystemExit(main())
