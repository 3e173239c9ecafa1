"""Which shipped CUTS model serves humans: a rule written before its rows (stop 26).

    for C in cuts cuts-fold0 cuts-fold1 cuts-fold2; do
        partialmatch bench faust-cuts --up-axis z --checkpoint $C --limit 40 --methods lbo \
            --json docs/results/faust_val_humans_$C.json
    done
    .venv/bin/python benchmarks/humans_model_rule.py docs/results/faust_val_humans_*.json

(``--up-axis z``: the pairs as stored, as every bench ran them before stop 40.)

Rerun in stop 40, the rule unchanged, after the benchmarks began to turn the humans
upright for the network (``bench faust-cuts``' default since then; decided before
these rows, as the model that serves humans was chosen with them lying down):

    for C in cuts cuts-fold0 cuts-fold1 cuts-fold2; do
        partialmatch bench faust-cuts --checkpoint $C --limit 40 --methods lbo \
            --json docs/results/faust_val_humans_upright_$C.json
    done
    .venv/bin/python benchmarks/humans_model_rule.py docs/results/faust_val_humans_upright_*.json

Its pick, ``cuts-fold2``, was ``partialmatch.bench.HUMANS_CHECKPOINT`` until stop 41, when
``benchmarks/humans_upright_rule.py`` replaced it with ``cuts-faust-fold2``.

PFARM (scans of people against the SMPL shape) has no training pairs of its own, and
its five pairs here are test pairs, so they cannot choose the model that serves humans.
The 40 FAUST validation pairs can: people too, cut from FAUST shapes remeshed like the
SMPL template, and no CUTS model has trained on them. (They are not untouched: each of
these four models was shipped by a rule on these same pairs, features.md.) The
candidates are the four partial-to-full CUTS models shipped with trainable diffusion
times; the models trained on humans lost to the CUTS ones on PFARM before
(docs/status.md, PFARM).

**The rule**, written and committed before any of the four runs above: each model runs
the 40 pairs with the default pipeline of this version (LBO field, the gated
orientation search). If the model with the highest mean IoU is not ``cuts`` and its mean
is at least 0.005 above ``cuts``'s, it becomes the default for humans (``bench pfarm``
without ``--checkpoint``); otherwise ``cuts`` stays the default. Ties go to ``cuts``.
PFARM is run with the winner once, after the choice.

Prints each model's mean precision, recall and IoU and the rule's verdict.
"""

from __future__ import annotations

import argparse
import json

from rules import verdict as rule_verdict

#: the margin the winner needs over ``cuts`` (mean IoU on the 40 pairs)
MARGIN = 0.005


def verdict(ious: dict[str, float], margin: float = MARGIN) -> str:
    """The model the rule picks from ``{checkpoint: mean IoU}`` (which must hold ``cuts``)."""
    return rule_verdict({k: [v] for k, v in ious.items()}, "cuts", margin)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", nargs="+", help="bench faust-cuts JSON files, one per checkpoint")
    a = ap.parse_args()
    rows = {}
    for path in a.results:
        d = json.loads(open(path).read())
        if d.get("dataset") != "faust-cuts" or d.get("n_pairs") != 40:
            raise SystemExit(f"{path}: not a run of the 40 FAUST validation pairs")
        rows[d["settings"]["checkpoint"]] = d
    if "cuts" not in rows:
        raise SystemExit("no run of the cuts model among the files")
    print(f"{'checkpoint':<12} {'precision':>9} {'recall':>7} {'IoU':>7}")
    for c, d in sorted(rows.items()):
        print(f"{c:<12} {d['precision']:9.3f} {d['recall']:7.3f} {d['iou']:7.3f}")
    pick = verdict({c: d["iou"] for c, d in rows.items()})
    print(f"rule (the best, if at least {MARGIN} above cuts): {pick}")


if __name__ == "__main__":
    main()
