"""The partial-to-partial anchors retuned for the CUTS fold models: a rule written
before its rows (stop 27).

The consistency filter (σ 0.1 / slack 1) and the spreading's residual bound (0.08, two
rounds) were chosen with the fine-tuned ``cp2p-fold*`` models (docs/p2p.md, tables E,
F, H); since stop 25 the CUTS fold models ``cuts-fold*`` are the default extractors of
``bench cp2p`` and have not been tuned for. Each fold model is tuned on its own
training pairs (both shapes in the other two folds; the pairs of tables E–I):

    for F in 0 1 2; do
        python -m partialmatch.p2p tune --checkpoint cuts-fold$F --folds OTHERS --stride 4 --limit 24 \
            --thresholds none --filters 0.05/1,0.1/1,0.2/1 --spreads 0.06x2,0.08x2,0.1x2,0.12x2 \
            --json docs/results/cp2p_tune_anchors_cutsfold$F.json
    done                                    # OTHERS: 1,2 for fold 0; 0,2 for fold 1; 0,1 for fold 2
    .venv/bin/python benchmarks/p2p_anchor_rule.py docs/results/cp2p_tune_anchors_cutsfold*.json

**The rule**, committed before any of the three runs: of the 12 rules (3 filters × 4
residuals, two rounds each, the default region rule with equal areas), the one with the
highest mean over the three folds of each fold's mean IoU replaces the default (filter
0.1/1, residual 0.08) if that mean is at least 0.005 above the default's and it loses
no more than 0.01 on any fold; otherwise the default stays. Ties go to the default. The
60 test pairs are run once after the choice, only if the default changes.

**A second rule**, committed after the first one's rows and before any of its own: the
first picked the grid's corner (the tightest filter and bound tried), so tighter ones
are tried around it, on the same pairs (``--filters 0.02/1,0.03/1,0.05/1 --spreads
0.04x2,0.05x2,0.06x2``, JSON ``cp2p_tune_anchors2_cutsfoldF.json``), against the new
default ``0.05/1 0.06x2`` (``--default``), with the same margin and fold loss. The test
pairs are run again only if the default changes.

**A third rule: re-posing shape 2** (stop 31), committed with the mechanism and before
any of its rows. Partial-to-full re-posing (docs/anchors.md, stop 28: one round on 10
eigenvectors, 0.806 → 0.818 on its tuning sets) is built for partial-to-partial
pairs: shape 2's input coordinates are moved along its placement on shape 1 (the
spreading's, else the mutual pairs'), its features extracted again and the anchors
found afresh (``P2PMatcher(repose=...)``). On the same training pairs, with the
current default anchors (``0.02/1 0.04x2``), one round on 5, 10 or 20 eigenvectors and
two rounds on 10:

    for F in 0 1 2; do
        python -m partialmatch.p2p tune --checkpoint cuts-fold$F --folds OTHERS --stride 4 --limit 24 \
            --thresholds none --filters 0.02/1 --spreads 0.04x2 --reposes off,5,10,20,10x2 \
            --json docs/results/cp2p_tune_repose_cutsfold$F.json
    done
    .venv/bin/python benchmarks/p2p_anchor_rule.py docs/results/cp2p_tune_repose_cutsfold*.json \
        --default "0.02/1 0.04x2"

The best by the mean over the folds replaces one pass if it gains at least 0.005 and
loses no more than 0.01 on any fold (ties to one pass). If that is the two-round
variant, it gives way to the best one-round variant when that is within 0.002 of it
and passes too (a round costs a feature pass and the anchors again). The 60 test pairs
are run once after the choice, only if the default changes. (It picked two rounds on
10 eigenvectors: 0.726 → 0.744.)

**A fourth rule: more rounds** (stop 31), committed after the third rule's rows and
before any of its own: the third picked the grid's edge (the most rounds tried), so
three and four rounds on 10 eigenvectors and two and three on 5 are tried on the same
pairs against the new default (``--reposes 10x2,10x3,10x4,5x2,5x3``, JSON
``cp2p_tune_repose2_cutsfoldF.json``, ``--default "0.02/1 0.04x2 r10x2"``), with the
same margin and fold loss. A variant with more rounds gives way to the best one with
fewer (the cheapest first) that is within 0.002 of it and passes too. The test pairs
are run again only if the default changes. (It kept two rounds on 10: the best, two on
5, gained 0.0013.)

**A fifth rule: a gate that undoes the re-posing** (stop 31), committed with the gate
and before any of its rows. On the third rule's rows re-posing lost more than 0.05 on 7
of the 71 pairs (gaining that much on 16). ``p2p.RePoseGate`` keeps the re-posed anchors
only if they score at least as well as the first pass's, else it takes the first pass's:
by map distortion (shape 2's placement on shape 1, ``anchors.map_distortion``; margins
1 and 1.5) or by the anchors' count (margin 1). On the same pairs, against two rounds on
10 without a gate (``--reposes 10x2 --repose-gates none,distortion,distortion:1.5,anchors``,
JSON ``cp2p_tune_gate_cutsfoldF.json``, ``--default "0.02/1 0.04x2 r10x2"``), the best by
the mean over the folds replaces no gate if it gains at least 0.005 and loses no more
than 0.01 on any fold. The test pairs are run again only if the default changes. (Every
gate lost, by 0.003–0.005: no gate.)

**A sixth rule: which shape to move** (stop 31), committed with the option and before any
of its rows. Re-posing moves shape 2, so the order of a pair matters. Moving shape 1
instead, or the shape whose first placement on the other covers the larger fraction of
its area (its displacement is then known on more of it; ``repose_move="covered"``), on
the same pairs against moving shape 2 (``--reposes 10x2 --repose-moves 2,1,covered``,
JSON ``cp2p_tune_move_cutsfoldF.json``, ``--default "0.02/1 0.04x2 r10x2"``): the best by
the mean over the folds replaces moving shape 2 if it gains at least 0.005 and loses no
more than 0.01 on any fold. The test pairs are run again only if the default changes.
(Shape 2 stays: moving shape 1 scored 0.010 lower, the better-covered shape 0.002.)

**A seventh rule: both ways** (stop 31), committed with the option and before its rows:
the order moves the mean by 0.010, so each shape is moved in its own two rounds and the
fields fitted to the anchors of both runs (``repose_move="both"``), on the same pairs
against moving shape 2 (``--reposes 10x2 --repose-moves 2,both``, JSON
``cp2p_tune_both_cutsfoldF.json``, ``--default "0.02/1 0.04x2 r10x2"``); same margin and
fold loss. The test pairs are run again only if the default changes.

Prints the table (mean IoU per fold, the mean, anchor precision) and the verdict.
"""

from __future__ import annotations

import argparse
import json

from rules import verdict

#: the gain the winner needs over the default (mean over the folds), and the most it may lose on a fold
MARGIN, FOLD_LOSS = 0.005, 0.01
#: the third and fourth rules: how far below the winner a re-posing with fewer rounds may be and still be taken
ROUNDS_TOLERANCE = 0.002
DEFAULT = "0.1/1 0.08x2"


def rule_label(filt: dict | None, spread: dict | None, repose: dict | None = None, gate: dict | None = None,
               move: str | None = None) -> str:
    """``"SIGMA/SLACK RESIDUALxROUNDS"`` of one tuned rule (``none`` where absent), with
    `` rKxR`` when it re-poses shape 2 (``K`` eigenvectors, ``R`` rounds), `` gSCORE:M``
    when a gate may undo that (``p2p.RePoseGate``) and `` mMOVE`` when it moves another
    shape than shape 2 (``P2PMatcher``'s ``repose_move``)."""
    f = "none" if filt is None else f"{filt['sigma']:g}/{filt['slack']:g}"
    s = "none" if spread is None else f"{spread['max_residual']:g}x{spread['rounds']}"
    r = "" if repose is None else f" r{repose['k']}x{repose['rounds']}"
    g = "" if gate is None else f" g{gate['score']}:{gate['margin']:g}"
    m = "" if move in (None, "2") else f" m{move}"
    return f"{f} {s}{r}{g}{m}"


def by_rounds(per_fold: dict[str, list[float]]) -> list[str]:
    """The re-posing rules (third and fourth) cheapest first, as :func:`rules.verdict`'s
    ``cheapest_first``: by rounds, then the best mean first (empty when none re-poses)."""
    rounds = {k: int(k.split(" r", 1)[1].split()[0].rsplit("x", 1)[1]) for k in per_fold if " r" in k}
    return sorted(rounds, key=lambda k: (rounds[k], -sum(per_fold[k])))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", nargs=3, help="the three tune JSON files, folds 0, 1, 2 in any order")
    ap.add_argument("--default", default=DEFAULT, help=f"the default rule's label (default {DEFAULT!r})")
    a = ap.parse_args()
    default = a.default
    runs = {}
    for path in a.results:
        d = json.loads(open(path).read())
        fold = d["checkpoint"].rsplit("fold", 1)[-1] if d.get("checkpoint") else None
        if fold not in {"0", "1", "2"} or not d["checkpoint"].startswith("cuts-fold"):
            raise SystemExit(f"{path}: not a tune run of a cuts-fold model")
        runs[int(fold)] = d
    if sorted(runs) != [0, 1, 2]:
        raise SystemExit("need one run of each of cuts-fold0, cuts-fold1, cuts-fold2")
    per_fold: dict[str, list[float]] = {}
    precision: dict[str, list[float]] = {}
    for f in (0, 1, 2):
        d = runs[f]
        none = [None] * len(d["iou"])          # runs before stop 31 did not re-pose
        for filt, spread, rp, g, mv, iou, prec in zip(d["filters"], d["spreads"], d.get("reposes") or none,
                                                      d.get("gates") or none, d.get("moves") or none, d["iou"],
                                                      d["anchor_precision"]):
            per_fold.setdefault(rule_label(filt, spread, rp, g, mv), []).append(iou)
            precision.setdefault(rule_label(filt, spread, rp, g, mv), []).append(prec)
    if default not in per_fold or any(len(v) != 3 for v in per_fold.values()):
        raise SystemExit("the three runs must tune the same rules, the default among them")
    print(f"{'filter spread':<36} {'fold 0':>7} {'fold 1':>7} {'fold 2':>7} {'mean':>7} {'anchor prec':>11}")
    for k, v in per_fold.items():
        print(f"{k:<36} {v[0]:7.4f} {v[1]:7.4f} {v[2]:7.4f} {sum(v) / 3:7.4f} {sum(precision[k]) / 3:11.3f}")
    fallback = by_rounds(per_fold)
    then = f"; more rounds give way to the best with fewer within {ROUNDS_TOLERANCE}" if fallback else ""
    print(f"rule (the best by the mean, if {MARGIN} above {default!r} and no fold {FOLD_LOSS} below{then}): "
          f"{verdict(per_fold, default, MARGIN, FOLD_LOSS, fallback, ROUNDS_TOLERANCE)}")


if __name__ == "__main__":
    main()
