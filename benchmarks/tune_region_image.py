"""The region cut to where the map lands (stop 37), on pairs that are no model's test
pairs: a rule written before its rows.

The field's level set is smooth on the full shape's first 15 eigenfunctions and is held
to at least the part's area (``region_scale`` (1.0, 1.5)), so around a small or thin
part it spills over onto surface that no partial vertex maps to: on the held-out CUTS
rows of stop 36 the worst small parts (david_7, david_11, horse_12, horse_13, michael_5)
have maps with a mean geodesic error near 0.03 and precision well under recall.
:func:`~partialmatch.matching.image_cut` keeps the region's vertices within ``r`` mean
edge lengths (edge-path length) of the final map's image, where that keeps at least the
part's area (``region_scale``'s lower bound); elsewhere the region stays as it is.

Where the idea comes from: those held-out rows (so the held-out CUTS folds are not
independent of the idea; HOLES and PFARM are), and a probe on the first tuning set's
fold-0 pairs (the 40 CUTS training pairs of ``cuts-fold0`` used by the earlier rules):
``r = 1`` +0.009, ``r = 2`` +0.004 there (the probe's script and files were lost with a
machine restart and are not committed). So this test takes the **second set** (fresh
pairs: ``--second-set``), all four kinds of set.

Variants (``PartialMatcher(region_image=r)``): ``base`` (the region as it is) and
``r0.5``, ``r1``, ``r1.5``, ``r2``. Each pair is prepared and matched once with the
default pipeline (``base``); each variant then applies
:meth:`~partialmatch.matching.PartialMatcher.cut_to_image`, what the matcher calls, to
``base``'s region and map (the field is seeded, so this is what
``PartialMatcher(region_image=r)`` gives, as
``tests/test_matching.py::test_region_image_rule_rows_are_the_matchers_own_results`` checks).

    for F in 0 1 2; do
        OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_region_image.py --dataset shrec16-cuts \\
            --checkpoint cuts-fold$F --train-of-fold $F --limit 40 --second-set \\
            --json docs/results/tune_region_image_second_cutstrain_fold$F.json
    done
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_region_image.py --dataset faust-cuts \\
        --checkpoint cuts-fold0 --limit 40 --second-set --json docs/results/tune_region_image_second_faust_fold0.json
    .venv/bin/python benchmarks/tune_region_image.py --verdict docs/results/tune_region_image_second_*.json

**The rule**, written before any of the four runs: the variant with the highest mean over
the four sets of each set's mean IoU replaces ``base`` if that mean is at least 0.005
above ``base``'s and it loses no more than 0.01 on any set; otherwise ``base`` stays
(ties go to it). If it changes, the held-out CUTS folds, HOLES and PFARM are run once
with the new default and reported, whatever they give.

**Its verdict: ``r1``**, +0.0051 (0.7910 → 0.7960: +0.0095, +0.0020, +0.0088 on the CUTS
training sets, 0 on FAUST, where no region was cut), so ``region_image=1`` is the default
since stop 37 (``r0.5`` +0.0025, ``r1.5`` +0.0028, ``r2`` −0.0010). The rows are of commit
556290d, whose nearest-row product was numpy's (reverted after timing; docs/status.md,
"New in stop 37").
"""

from __future__ import annotations

from rules import variants_main

#: label -> radius in mean edge lengths; None: the region as it is
VARIANTS = {"base": None, "r0.5": 0.5, "r1": 1.0, "r1.5": 1.5, "r2": 2.0}
DEFAULT = "base"
MARGIN, SET_LOSS = 0.005, 0.01


def pair_row(matcher, pair, variants: dict) -> dict:
    """``{"name", "iou": {label: IoU}, "precision", "recall", "cut": {label: bool},
    "fraction"}`` of one pair, prepared and matched once."""
    from partialmatch.mesh import total_area
    from partialmatch.metrics import region_scores

    if matcher.region_image is not None:
        raise ValueError("tune_region_image's base is the region as it is: a matcher with region_image=None")
    prep = matcher.prepare(pair.full, pair.part, normalize=pair.norm is None)
    if prep.to_full is not None:
        raise RuntimeError(f"{pair.name}: the full shape was decimated; image_cut here needs its own vertices")
    gt, areas = pair.gt_region(), pair.full_areas
    base = matcher.match_prepared(prep)
    target = base.target_area * total_area(prep.full)       # the part's area, as the matcher's target
    row = {"name": pair.name, "iou": {}, "precision": {}, "recall": {}, "cut": {},
           "fraction": float(base.target_area)}
    for label, r in variants.items():
        cut = None if r is None else matcher.cut_to_image(prep, base.region, base.map, target, r)
        s = region_scores(base.region if cut is None else cut, gt, areas)
        for key in ("iou", "precision", "recall"):
            row[key][label] = s[key]
        row["cut"][label] = cut is not None
    return row


def main(argv=None) -> int:
    return variants_main(argv, __doc__, VARIANTS, pair_row, DEFAULT, MARGIN, SET_LOSS,
                         matcher_kw={"region_image": None})


if __name__ == "__main__":
    raise SystemExit(main())
