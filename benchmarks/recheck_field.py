"""The field's settings and the region's bounds rechecked on the current pipeline
(stop 35), on pairs that are no model's test pairs.

The field's settings (``FieldConfig``: ``k = 15``, unlabelled weight 0.1, λ = 0.1,
100 steps) were chosen before the anchors were spread (docs/fields.md, "Rechecked with
the real, filtered anchors"), and the region's bounds (the level set held within
1.0–1.5× the part's area) with the fold models and the pipeline of stop 20
(``tune_region_scale.py``). The anchors have changed much since (spreading, re-posing,
trainable diffusion times: CUTS 0.755 → 0.817), so both are measured again here on the
four tuning sets of the rules since stop 28, with the verdict of those rules
(``rules.py``: a variant replaces the default only if its mean over the four sets is
0.005 above the default's and it loses no more than 0.01 on any set).

Not a rule written before its rows: a probe of this stop ran the same variants on two
of the four sets (CUTS training pairs of ``cuts-fold1``, FAUST validation pairs) first
and found no variant 0.005 above the default on both, so this script records the
recheck on all four.

Each pair is prepared and matched once with the default pipeline (``base``); the field
variants then fit the field again on the same anchors (``PartialMatcher.match_prepared``
memoises them), and the bounds variants cut ``base``'s field at its level set held
within other bounds (:func:`partialmatch.fields.level_region`, as the matcher cuts):

* ``k10``, ``k20``, ``k30``: LBO eigenvectors of the field's input (``k``);
* ``pu03``, ``pu30``: the unlabelled vertices' weight as negatives (``pu_weight`` 0.03, 0.3);
* ``st200``: 200 steps; ``aw03``, ``aw003``: the area term's weight λ 0.3, 0.03;
* ``b{low}-{high}``: the bounds on the region's area, × the part's (``b1-1.5`` is
  ``base``'s own cut and must equal it).

    for F in 0 1 2; do
        OMP_NUM_THREADS=1 .venv/bin/python benchmarks/recheck_field.py --dataset shrec16-cuts \\
            --checkpoint cuts-fold$F --train-of-fold $F --limit 40 --json docs/results/recheck_field_cutstrain_fold$F.json
    done
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/recheck_field.py --dataset faust-cuts \\
        --checkpoint cuts-fold0 --limit 40 --json docs/results/recheck_field_faust_fold0.json
    .venv/bin/python benchmarks/recheck_field.py --verdict docs/results/recheck_field_*.json
"""

from __future__ import annotations

from rules import variants_main
from tune_region_scale import bounds_label

#: label -> FieldConfig changes (``{}``: the default, ``base``)
FIELDS = {"base": {}, "k10": {"k": 10}, "k20": {"k": 20}, "k30": {"k": 30}, "pu03": {"pu_weight": 0.03},
          "pu30": {"pu_weight": 0.3}, "st200": {"steps": 200}, "aw03": {"area_weight": 0.3},
          "aw003": {"area_weight": 0.03}}
#: (low, high) × the part's area: the bounds on the level set of ``base``'s field
BOUNDS = ((1.0, 1.5), (1.0, 1.2), (1.0, 1.3), (0.9, 1.3), (0.9, 1.5), (1.0, 2.0), (1.1, 1.5), (0.8, 2.0))
VARIANTS = {**FIELDS, **{"b" + bounds_label(lo, hi): (lo, hi) for lo, hi in BOUNDS}}
DEFAULT = "base"
MARGIN, SET_LOSS = 0.005, 0.01


def pair_row(matcher, pair, variants: dict) -> dict:
    """``{"name", "iou": {label: IoU}, "precision": {...}, "recall": {...}, "mutual"}`` of
    one pair, prepared once; ``base`` is matched first whatever ``variants`` holds (the
    bounds variants cut its field)."""
    from partialmatch.fields import level_region
    from partialmatch.metrics import region_scores

    prep = matcher.prepare(pair.full, pair.part, normalize=pair.norm is None)
    gt, areas = pair.gt_region(), pair.full_areas
    base = matcher.match_prepared(prep)
    target = base.target_area * areas.sum()
    row = {"name": pair.name, "iou": {}, "precision": {}, "recall": {}, "mutual": base.mutual_fraction}
    for label, setting in variants.items():
        if label in FIELDS:
            res = base if not setting else matcher.match_prepared(prep, field=matcher.field_config.with_(**setting))
            region = res.region
        else:
            lo, hi = setting
            region = level_region(base.probabilities, areas, matcher.field_config, lo * target, hi * target)
        s = region_scores(region, gt, areas)
        for k in ("iou", "precision", "recall"):
            row[k][label] = s[k]
    return row


def main(argv=None) -> int:
    return variants_main(argv, __doc__, VARIANTS, pair_row, DEFAULT, MARGIN, SET_LOSS)


if __name__ == "__main__":
    raise SystemExit(main())
