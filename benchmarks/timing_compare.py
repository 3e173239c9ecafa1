"""Compare the seconds per pair of benchmark runs over the same pairs (an A/B timing).

    python benchmarks/timing_compare.py runs/timing/base.json runs/timing/new.json \
        [--method lbo] [--json docs/results/timing_compare.json]

For each run (a ``partialmatch bench`` JSON; the first is the reference) it prints the
mean and median seconds per pair, the same over the pairs the orientation search
searched (their rows' notes name the search) and over the others, the median ratio of
each pair's seconds to the reference's, and how many pairs have exactly the
reference's IoU. Pairs missing from a run are left out of its row. The runs should
have had the machine to themselves with the same thread counts; the ratios on code
both runs share tell how much the machine itself differed between them.
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def searched(row: dict, method: str) -> bool:
    """Whether the orientation search tried other orientations on this pair: its
    notes say what the search kept (a pair that passed the gate has no such note)."""
    notes = row["methods"][method].get("notes", [])
    return any(n.startswith("orientation search:") for n in notes)


def compare(runs: list[dict], method: str = "lbo") -> list[dict]:
    """One summary per run ``{pairs, mean, median, searched, mean_searched,
    mean_unsearched, ratio_median, ratio_median_searched, ratio_median_unsearched,
    same_iou}``; the ratios and ``same_iou`` are against ``runs[0]`` on the pairs both hold,
    the search split is the reference's."""
    ref = {r["name"]: r for r in runs[0]["pairs"] if method in r["methods"]}
    out = []
    for run in runs:
        rows = [r for r in run["pairs"] if method in r["methods"] and r["name"] in ref]
        sec = np.array([r["methods"][method]["seconds"] for r in rows])
        ref_sec = np.array([ref[r["name"]]["methods"][method]["seconds"] for r in rows])
        s = np.array([searched(ref[r["name"]], method) for r in rows], dtype=bool)
        ratio = sec / ref_sec
        same = sum(r["methods"][method]["iou"] == ref[r["name"]]["methods"][method]["iou"] for r in rows)

        def mean(x):
            return float(np.mean(x)) if len(x) else float("nan")

        def median(x):
            return float(np.median(x)) if len(x) else float("nan")

        out.append({"pairs": len(rows), "mean": mean(sec), "median": median(sec), "searched": int(s.sum()),
                    "mean_searched": mean(sec[s]), "mean_unsearched": mean(sec[~s]),
                    "ratio_median": median(ratio), "ratio_median_searched": median(ratio[s]),
                    "ratio_median_unsearched": median(ratio[~s]), "same_iou": int(same)})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="bench JSON files; the first is the reference")
    ap.add_argument("--method", default="lbo")
    ap.add_argument("--json", default=None, help="write the table here")
    args = ap.parse_args()
    summary = compare([json.loads(open(p).read()) for p in args.runs], args.method)
    cols = [("pairs", 5, 0), ("mean", 7, 2), ("median", 7, 2), ("searched", 8, 0), ("mean_searched", 13, 2),
            ("mean_unsearched", 15, 2), ("ratio_median", 12, 3), ("ratio_median_searched", 21, 3),
            ("ratio_median_unsearched", 23, 3), ("same_iou", 8, 0)]
    print("run".ljust(40) + " ".join(c.rjust(w) for c, w, _ in cols))
    for path, s in zip(args.runs, summary):
        print(path[-40:].ljust(40) + " ".join(f"{s[c]:{w}.{d}f}" if d else f"{s[c]:{w}d}" for c, w, d in cols))
    if args.json:
        from partialmatch.bench import write_result

        write_result(args.json, {"method": args.method, "runs": dict(zip(args.runs, summary))})


if __name__ == "__main__":
    main()
