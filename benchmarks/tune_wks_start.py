"""A WKS start for parts the network's features fail on (stop 34), on pairs that are no
model's test pairs: a rule written before its rows.

The xyz-input network fails on parts in poses far from the full shape's (CUTS
victoria: a crouching or lying body against a T-pose), and re-posing cannot mend it,
since it moves the part along a map that is already wrong. Wave kernel signatures do
not see the pose. :class:`partialmatch.matching.WKSStart` tries, where the re-posed
pass finds fewer than ``gate`` of the part's vertices in mutual pairs, a WKS pass
(anchors, filter, spreading, no field) whose map the part is re-posed along instead;
the network's features of that part replace the re-posed ones if they find more mutual
pairs, and the pair is matched from there (``rounds`` more re-posed rounds, then the
field).

A probe before this rule (``runs/``, not committed), on the 40 CUTS training pairs of
`cuts-fold0` and of `cuts-fold1` (two of the four sets below, so those are not
independent of the choice to try it; the held-out CUTS folds, HOLES and PFARM are),
re-posed along the WKS matcher's whole match (with its field) and found: 0.807 → 0.817
(fold 0) and 0.857 → 0.861 (fold 1) with a gate of 0.05, from 2 and 1 switched pairs
(fold 0: victoria parts 10 and 14; fold 1: victoria part 14). Which map WKS gives, the
gate and the rounds are therefore left to this rule.

Each pair is prepared once with the default pipeline; each variant then matches it:

* ``off``: no WKS start (the default until this rule);
* ``g05``, ``g10``: tried below 5 % / 10 % of the part's vertices in mutual pairs, the
  field fitted right after the WKS re-posing;
* ``g05x1``, ``g10x1``: the same with one more re-posed round (along the network's map
  of the re-posed part) before the field.

    for F in 0 1 2; do
        OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_wks_start.py --dataset shrec16-cuts \\
            --checkpoint cuts-fold$F --train-of-fold $F --limit 40 --json docs/results/tune_wks_start_cutstrain_fold$F.json
    done
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_wks_start.py --dataset faust-cuts \\
        --checkpoint cuts-fold0 --limit 40 --json docs/results/tune_wks_start_faust_fold0.json
    .venv/bin/python benchmarks/tune_wks_start.py --verdict docs/results/tune_wks_start_*.json

The four sets are those of the rules of stops 28 and 30 (the same pairs), so ``off``'s
rows must equal the default's rows of ``tune_rounds.py`` (``k10-f32``) where nothing
else changed since.

**The rule**, committed before any of the four runs: the variant with the highest mean
over the four sets of each set's mean IoU replaces ``off`` if that mean is at least
0.005 above ``off``'s and it loses no more than 0.01 on any set; otherwise ``off``
stays (ties go to it). If one wins, the cheapest variant (``g05``, ``g05x1``, ``g10``,
``g10x1``) whose mean is within 0.002 of the winner's and which passes the same two
tests is chosen instead. The held-out CUTS pairs (and HOLES, PFARM) are run once after
the choice, only if the default changes, and the interleaved timing then says what it
costs.
"""

from __future__ import annotations

from rules import variants_main

#: label -> (gate, rounds) of the WKS start; None: none
VARIANTS = {"off": None, "g05": (0.05, 0), "g10": (0.10, 0), "g05x1": (0.05, 1), "g10x1": (0.10, 1)}
DEFAULT = "off"
CHEAPEST_FIRST = ["off", "g05", "g05x1", "g10", "g10x1"]
MARGIN, SET_LOSS, TOLERANCE = 0.005, 0.01, 0.002


def pair_row(matcher, pair, variants: dict) -> dict:
    """``{"name", "iou": {label: IoU}, "seconds": {label: seconds}, "started": {label:
    "not tried" | "kept" | "switched"}}`` of one pair, prepared once (the seconds count
    memoised steps at their first cost)."""
    from partialmatch.matching import WKSStart
    from partialmatch.metrics import region_scores

    prep = matcher.prepare(pair.full, pair.part, normalize=pair.norm is None)
    gt, areas = pair.gt_region(), pair.full_areas
    row = {"name": pair.name, "iou": {}, "seconds": {}, "started": {}}
    for label, setting in variants.items():
        start = None if setting is None else WKSStart(gate=setting[0], rounds=setting[1])
        res = matcher.match_prepared(prep, wks_start=start)
        note = next((n for n in res.notes if n.startswith("WKS start")), None)
        row["iou"][label] = region_scores(res.region, gt, areas)["iou"]
        row["seconds"][label] = res.seconds["total"]
        row["started"][label] = ("not tried" if note is None else
                                 "switched" if "matched from there" in note else "kept")
    return row


def main(argv=None) -> int:
    return variants_main(argv, __doc__, VARIANTS, pair_row, DEFAULT, MARGIN, SET_LOSS,
                         cheapest_first=CHEAPEST_FIRST, tolerance=TOLERANCE)


if __name__ == "__main__":
    raise SystemExit(main())
