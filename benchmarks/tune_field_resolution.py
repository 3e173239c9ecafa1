"""The field's resolution scaled with the region's size (stop 36), on pairs that are no
model's test pairs: a rule written before its rows.

The LBO field's input is the full shape's first ``k = 15`` eigenvectors, whatever the
part's size. By Weyl's law the ``k``-th eigenfunction's wavelength on a surface of area
``A`` is about ``sqrt(4πA / k)``, so the smallest region a level set of ``k``
eigenfunctions can draw has an area of order ``A / k``: a part of a tenth of the full
shape's area gets a field too smooth to hold it, and its region comes out too large
(held at the upper bound, 1.5× the part's area, with precision well under recall).

Where the idea comes from: the recheck of stop 35 (``recheck_field.py``) on the same four
sets. Split by the part's area fraction into quartiles, ``k = 30`` gained +0.012 on the
smallest quarter of the pairs (fraction 0.13–0.29) and −0.001 to +0.003 on the others,
and 200 steps +0.010 and +0.001 to +0.003. So these sets are not independent of the idea;
the held-out CUTS folds, HOLES and PFARM are.

Variants (``FieldConfig(k_area=a0, k_max=...)``, :meth:`~partialmatch.fields.FieldConfig.k_for`):
``k = min(k_max, max(15, round(15 · a0 / a)))`` for the part's area fraction ``a``
(of the full shape's area; the matcher's ``target_area``), so that the field keeps about
as many eigenfunctions per unit of region area as ``k = 15`` gives a region of fraction ``a0``:

* ``a0.3``, ``a0.4``, ``a0.5``: ``a0`` 0.3, 0.4, 0.5, ``k_max`` 60;
* ``a0.4x90``: ``a0`` 0.4, ``k_max`` 90.

Each pair is prepared and matched once with the default pipeline (``base``); each variant
then fits the last pass's field again on the same anchors with its ``k`` (a variant whose
``k`` is 15 on a pair is ``base`` there).

    for F in 0 1 2; do
        OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_field_resolution.py --dataset shrec16-cuts \\
            --checkpoint cuts-fold$F --train-of-fold $F --limit 40 \\
            --json docs/results/tune_field_resolution_cutstrain_fold$F.json
    done
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_field_resolution.py --dataset faust-cuts \\
        --checkpoint cuts-fold0 --limit 40 --json docs/results/tune_field_resolution_faust_fold0.json
    .venv/bin/python benchmarks/tune_field_resolution.py --verdict docs/results/tune_field_resolution_*.json

**The rule**, written before any of the four runs: the variant with the highest mean over
the four sets of each set's mean IoU replaces ``base`` if that mean is at least 0.005
above ``base``'s and it loses no more than 0.01 on any set; otherwise ``base`` stays
(ties go to it). The held-out CUTS pairs are run once afterwards, only if the default
changes.

**Verdict of the four runs: ``base``** (``a0.5``, the best, +0.0038). Every CUTS training
set gained 0.005–0.006 and the FAUST set lost 0.001; the gain is all on the parts under
three tenths of the area, which the sets hold few of (51 of 160).

**A second test, on fresh pairs**, written after that verdict and before any of its rows:
the same four kinds of set, but pairs that neither the first test nor the rules since stop
28 used (``--second-set``; some earlier rules, of the anchors and the orientation search,
took all of a fold model's training shapes): the other 40 training shapes of each fold
model and FAUST pairs 40–79, with ``a0.5`` alone against
``base`` (no other variant, no other setting). The same rule: ``a0.5`` becomes the default
if its mean over these four sets is at least 0.005 above ``base``'s and it loses no more
than 0.01 on any of them; then the held-out CUTS folds, HOLES and PFARM are run once with
it and reported, whatever they give.

    for F in 0 1 2; do
        OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_field_resolution.py --dataset shrec16-cuts \
            --checkpoint cuts-fold$F --train-of-fold $F --limit 40 --second-set --variants base,a0.5 \
            --json docs/results/tune_field_resolution_second_cutstrain_fold$F.json
    done
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_field_resolution.py --dataset faust-cuts \
        --checkpoint cuts-fold0 --limit 40 --second-set --variants base,a0.5 \
        --json docs/results/tune_field_resolution_second_faust_fold0.json
    .venv/bin/python benchmarks/tune_field_resolution.py --verdict docs/results/tune_field_resolution_second_*.json

**Its verdict: ``base`` again** (``a0.5`` +0.0046: +0.0075, +0.0018, +0.0082 on the CUTS
training sets, +0.0007 on FAUST), so the default stays and the held-out sets were not run.
"""

from __future__ import annotations

from rules import variants_main

#: label -> (a0, k_max); None: the default (k = 15 on every pair)
VARIANTS = {"base": None, "a0.3": (0.3, 60), "a0.4": (0.4, 60), "a0.5": (0.5, 60), "a0.4x90": (0.4, 90)}
DEFAULT = "base"
MARGIN, SET_LOSS = 0.005, 0.01


def pair_row(matcher, pair, variants: dict) -> dict:
    """``{"name", "iou": {label: IoU}, "precision", "recall", "k": {label: k}, "fraction",
    "mutual"}`` of one pair, prepared once and matched with ``base`` first."""
    from partialmatch.metrics import region_scores

    prep = matcher.prepare(pair.full, pair.part, normalize=pair.norm is None)
    gt, areas = pair.gt_region(), pair.full_areas
    base = matcher.match_prepared(prep)
    k0 = matcher.field_config.k
    row = {"name": pair.name, "iou": {}, "precision": {}, "recall": {}, "k": {},
           "fraction": float(base.target_area), "mutual": base.mutual_fraction}
    for label, setting in variants.items():
        fc = matcher.field_config if setting is None else matcher.field_config.with_(k_area=setting[0],
                                                                                    k_max=setting[1])
        k = fc.k_for(base.target_area)       # FieldConfig.k_for, as the field takes it
        res = base if k == k0 else matcher.match_prepared(prep, field=fc)
        s = region_scores(res.region, gt, areas)
        for key in ("iou", "precision", "recall"):
            row[key][label] = s[key]
        row["k"][label] = k
    return row


def main(argv=None) -> int:
    return variants_main(argv, __doc__, VARIANTS, pair_row, DEFAULT, MARGIN, SET_LOSS)


if __name__ == "__main__":
    raise SystemExit(main())
