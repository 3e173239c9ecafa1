"""Does a model trained on with upright FAUST humans serve humans better? A rule written
and committed before its rows (stop 41).

The candidate: ``cuts-fold2`` (the model that serves humans, ``bench.HUMANS_CHECKPOINT``)
trained on with the 26 FAUST training pairs added, turned upright as the network sees
humans at matching time (``train --extra faust-cuts``, whose default ``--extra-frame
upright`` is new in stop 41; stop 29's run gave the network the humans lying on their
backs). Everything else is the recipe of the shipped fold models:

    OMP_NUM_THREADS=2 partialmatch train --dataset shrec16-cuts --fold 2 --seed 0 --init cuts-fold2 \\
        --lr 2.5e-4 --out runs/hu/fold2.pt --max-epochs 60 --max-minutes 32 --full-verts 2000 \\
        --workers 2 --match-weight 1 --extra faust-cuts

Two sets of pairs, each run with both models and the default pipeline:

    for C in cuts-fold2 runs/hu/fold2.pt; do
        partialmatch bench faust-cuts --checkpoint $C --limit 40 --methods lbo --json R/faust_val_$C.json
        partialmatch bench shrec16-cuts --checkpoint $C --pairs benchmarks/cuts_fold2_humans.txt \\
            --methods lbo --json R/cuts_fold2_humans_$C.json
    done
    .venv/bin/python benchmarks/humans_upright_rule.py --default R/faust_val_cuts-fold2.json \\
        R/cuts_fold2_humans_cuts-fold2.json --candidate R/faust_val_runs_hu_fold2.json \\
        R/cuts_fold2_humans_runs_hu_fold2.json

1. the 40 FAUST validation pairs (persons 0–5). Not independent of the candidate's
   training: its FAUST pairs show persons 6–9 in the same ten poses, so this set flatters
   it (stop 29's run gained 0.015 here and lost on CUTS and PFARM).
2. the 15 human pairs (david, michael, victoria) of CUTS fold 2 (listed in
   ``benchmarks/cuts_fold2_humans.txt``). Neither model trained on them: fold 2 is
   ``cuts-fold2``'s held-out fold, and FAUST shows other people. This is the set that
   says whether the extra humans generalise.

**The rule**: the candidate becomes the model that serves humans (``bench pfarm`` and
``bench faust-cuts`` without ``--checkpoint``) if its mean IoU over the two sets is at
least 0.005 above ``cuts-fold2``'s and it is below ``cuts-fold2`` on neither set
(:func:`rules.verdict` with ``set_loss`` 0). Otherwise ``cuts-fold2`` stays. PFARM (five
test pairs) is run once with both models after the verdict and reported, whatever it
says; it does not choose. The CUTS protocol's fold models are not touched either way:
the candidate has trained on shapes from outside SHREC'16.

Prints each model's mean precision, recall and IoU on each set and the verdict.
"""

from __future__ import annotations

import argparse
import json

from rules import verdict

DEFAULT = "cuts-fold2"
#: (data set, number of pairs) of the two sets, in order
SETS = (("faust-cuts", 40), ("shrec16-cuts", 15))


def read_set(path: str, expect: tuple[str, int]) -> dict:
    d = json.loads(open(path).read())
    if (d.get("dataset"), d.get("n_pairs")) != expect:
        raise SystemExit(f"{path}: not a run of the {expect[1]} pairs of {expect[0]}")
    return d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--default", nargs=2, required=True, metavar=("FAUST_JSON", "CUTS_JSON"),
                    help="bench JSON of cuts-fold2 on the two sets, in order")
    ap.add_argument("--candidate", nargs=2, required=True, metavar=("FAUST_JSON", "CUTS_JSON"),
                    help="bench JSON of the candidate on the two sets, in order")
    a = ap.parse_args()
    runs = {"default": [read_set(p, s) for p, s in zip(a.default, SETS)],
            "candidate": [read_set(p, s) for p, s in zip(a.candidate, SETS)]}
    names = {k: [[r["name"] for r in d["pairs"]] for d in ds] for k, ds in runs.items()}
    if names["candidate"] != names["default"]:
        raise SystemExit("the candidate's runs are not on the default's pairs")
    print(f"{'model':<10} {'set':<14} {'precision':>9} {'recall':>7} {'IoU':>7}")
    for label, ds in runs.items():
        for d in ds:
            print(f"{label:<10} {d['dataset']:<14} {d['precision']:9.3f} {d['recall']:7.3f} {d['iou']:7.3f}")
    per_set = {k: [d["iou"] for d in ds] for k, ds in runs.items()}
    pick = verdict(per_set, "default", margin=0.005, set_loss=0.0)
    print(f"rule (the candidate if 0.005 above {DEFAULT} over the two sets and below it on neither): "
          f"{'the candidate' if pick == 'candidate' else DEFAULT}")


if __name__ == "__main__":
    main()
