"""Test-time re-posing (:class:`partialmatch.matching.RePose`, stop 28) on pairs that are
no model's test pairs: a rule written before its rows.

After a first match, the part's input coordinates are moved along the map (the
displacement low-passed onto the part's first 10 eigenvectors), its features extracted
again, and the pair matched again. A probe (``runs/``, not committed) tried it on the 40
FAUST validation pairs with ``cuts-fold0`` (mean IoU 0.739 → 0.758 with 10
eigenvectors, 0.748 with 30, 0.744 with 60) and on 31 training pairs of ``cuts-fold2``
(0.873 → 0.883 with 10, 0.884 with 30), both with a field fitted in the first pass.
Without it (the variants below) the first map is the spreading's alone; on 9 training
pairs of ``cuts-fold0`` that gave the same IoUs, the spreading placing every partial
vertex there (on FAUST parts it leaves some unplaced, about 20 % on two pairs, and the
IoUs differ). Those probe pairs are
among the sets below, so this rule's sets are not independent of the choice of 10
eigenvectors; the held-out CUTS folds, HOLES and PFARM are.

Each pair is prepared once with the default pipeline (its orientation chosen as
shipped); each variant then matches it:

* ``off``: one pass (the default until now);
* ``k10``: one re-posed round, both passes spread as the matcher (64 landmarks, three rounds);
* ``k10-fast``: the first pass spread from 32 landmarks in two rounds (the orientation
  search's spreading, which a searched pair has computed already), the second as the matcher;
* ``k10-32x2``: both passes spread from 32 landmarks in two rounds.

    for F in 0 1 2; do
        OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_repose.py --dataset shrec16-cuts \\
            --checkpoint cuts-fold$F --train-of-fold $F --limit 40 --json docs/results/tune_repose_cutstrain_fold$F.json
    done
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_repose.py --dataset faust-cuts \\
        --checkpoint cuts-fold0 --limit 40 --json docs/results/tune_repose_faust_fold0.json
    .venv/bin/python benchmarks/tune_repose.py --verdict docs/results/tune_repose_*.json

**The rule**, committed before any of the four runs: the variant with the highest mean
over the four sets of each set's mean IoU replaces ``off`` if that mean is at least
0.005 above ``off``'s and it loses no more than 0.01 on any set; otherwise ``off`` stays
(ties go to it). If one wins, the cheapest variant (``k10-32x2``, then ``k10-fast``, then
``k10``) whose mean is within 0.002 of the winner's and which passes the same two tests
is chosen instead: the default pipeline takes 4.6 s of the 5 s per CUTS pair the issue
allows, and a second pass costs a feature pass and an anchor stage. The held-out CUTS
pairs are run once after the choice, only if the default changes.
"""

from __future__ import annotations

from dataclasses import replace

from rules import variants_main

#: label -> (first pass's spreading, second's): "matcher" or (landmarks, rounds); None: no re-posing
VARIANTS = {"off": None, "k10": ("matcher", "matcher"), "k10-fast": ((32, 2), "matcher"),
            "k10-32x2": ((32, 2), (32, 2))}
DEFAULT = "off"
CHEAPEST_FIRST = ["off", "k10-32x2", "k10-fast", "k10"]
MARGIN, SET_LOSS, TOLERANCE = 0.005, 0.01, 0.002


def pair_row(matcher, pair, variants: dict) -> dict:
    """``{"name", "iou": {label: IoU}}`` of one pair, prepared once."""
    from partialmatch.matching import RePose
    from partialmatch.metrics import region_scores

    prep = matcher.prepare(pair.full, pair.part, normalize=pair.norm is None)
    gt, areas = pair.gt_region(), pair.full_areas
    base = matcher.spread_config
    row = {"name": pair.name, "iou": {}}
    for label, spreads in variants.items():
        if spreads is None:
            res = matcher.match_prepared(prep, repose=None)
        else:
            first, second = (s if s == "matcher" else replace(base, landmarks=s[0], rounds=s[1]) for s in spreads)
            res = matcher.match_prepared(prep, repose=RePose(k=10, first_spread=first),
                                         spread=base if second == "matcher" else second)
        row["iou"][label] = region_scores(res.region, gt, areas)["iou"]
    return row


def main(argv=None) -> int:
    return variants_main(argv, __doc__, VARIANTS, pair_row, DEFAULT, MARGIN, SET_LOSS, {"repose": None},
                         cheapest_first=CHEAPEST_FIRST, tolerance=TOLERANCE)     # one pass: the variants re-pose


if __name__ == "__main__":
    raise SystemExit(main())
