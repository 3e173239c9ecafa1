"""How sure a match is: the fraction of the part's vertices in mutual nearest-neighbour
pairs, as a warning of failed matches (stop 34), chosen on pairs that are no model's
test pairs by a rule written before its rows, and checked on the held-out benchmarks.

A user matching their own meshes has no ground truth. The features' own agreement is
free: :attr:`partialmatch.matching.MatchResult.mutual_fraction`, the fraction of
partial vertices whose most similar full vertex has them as its most similar partial
vertex, in the pass that made the result. A probe (``runs/``, not committed) on the 80
CUTS training pairs of `cuts-fold0` and `cuts-fold1` found all six pairs under 7 %
scoring under 0.5 (Spearman 0.71 between the fraction and the IoU).

Three modes:

* rows of the default pipeline on tuning pairs (:func:`partialmatch.bench.tuning_parser`'s
  arguments), each ``{"name", "iou", "mutual_fraction"}``:

      for F in 0 1 2; do
          OMP_NUM_THREADS=1 .venv/bin/python benchmarks/confidence.py --dataset shrec16-cuts --checkpoint cuts-fold$F \\
              --train-of-fold $F --limit 40 --json docs/results/confidence_cutstrain_fold$F.json
      done
      OMP_NUM_THREADS=1 .venv/bin/python benchmarks/confidence.py --dataset faust-cuts --checkpoint cuts-fold0 \\
          --limit 40 --json docs/results/confidence_faust_fold0.json

* ``--choose FILE ...``: the rule's threshold on those rows (below);
* ``--report FILE ... --threshold T [--plot OUT.png]``: how the threshold does on other
  rows: a tuning run's, or a benchmark's JSON (``partialmatch bench``; its ``lbo`` rows
  carry ``mutual_fraction`` since stop 34), with a scatter plot of the fraction against
  the IoU.

**The rule**, committed before any of its rows: a match *failed* if its IoU is under
0.5. Of the thresholds 0.02, 0.03, …, 0.15, the one whose warning (a fraction below it)
has the highest F1 score for failures over the pooled rows of the four sets is chosen
(ties: the smaller, which warns less). If that F1 is under 0.5 no threshold is chosen
and matches carry no warning. The held-out CUTS, HOLES and PFARM pairs are reported
once, after the choice.
"""

from __future__ import annotations

import json
import sys

import numpy as np

FAILED_BELOW = 0.5
CANDIDATES = tuple(round(0.01 * i, 2) for i in range(2, 16))
MIN_F1 = 0.5


def pair_row(matcher, pair) -> dict:
    """``{"name", "iou", "mutual_fraction"}`` of the default pipeline on one pair."""
    from partialmatch.metrics import region_scores

    res = matcher.match(pair.full, pair.part, normalize=pair.norm is None)
    return {"name": pair.name, "iou": region_scores(res.region, pair.gt_region(), pair.full_areas)["iou"],
            "mutual_fraction": res.mutual_fraction}


def read_rows(path: str) -> list[dict]:
    """``[{"name", "iou", "mutual_fraction"}]`` of a tuning run of this script or of a
    benchmark JSON (its ``lbo`` method; rows without ``mutual_fraction`` are refused)."""
    d = json.loads(open(path).read())
    if "methods" not in d["pairs"][0]:
        return d["pairs"]
    rows = [{"name": p["name"], **{k: p["methods"]["lbo"].get(k) for k in ("iou", "mutual_fraction")}}
            for p in d["pairs"] if "lbo" in p["methods"]]
    if any(r["mutual_fraction"] is None for r in rows):
        raise SystemExit(f"{path}: its rows carry no mutual_fraction (a benchmark run before stop 34)")
    return rows


def flag_scores(iou: np.ndarray, mutual: np.ndarray, threshold: float) -> dict:
    """The warning ``mutual < threshold`` as a detector of failures (``iou`` under
    :data:`FAILED_BELOW`): counts, precision, recall and F1 (0 where undefined), and the
    mean IoU of the warned matches and of the others (NaN where there are none)."""
    failed, flagged = iou < FAILED_BELOW, mutual < threshold
    hit = int((failed & flagged).sum())
    precision = hit / flagged.sum() if flagged.any() else 0.0
    recall = hit / failed.sum() if failed.any() else 0.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    mean = lambda m: float(iou[m].mean()) if m.any() else float("nan")
    return {"pairs": len(iou), "failed": int(failed.sum()), "flagged": int(flagged.sum()), "flagged_failed": hit,
            "precision": float(precision), "recall": float(recall), "f1": float(f1),
            "mean_iou_flagged": mean(flagged), "mean_iou_others": mean(~flagged)}


def choose(rows: list[dict]) -> tuple[float | None, list[dict]]:
    """The rule's threshold on ``rows`` (``None``: none reaches :data:`MIN_F1`) and every
    candidate's :func:`flag_scores`."""
    iou = np.array([r["iou"] for r in rows])
    mutual = np.array([r["mutual_fraction"] for r in rows])
    table = [{"threshold": t, **flag_scores(iou, mutual, t)} for t in CANDIDATES]
    best = max(table, key=lambda r: (r["f1"], -r["threshold"]))
    return (best["threshold"] if best["f1"] >= MIN_F1 else None), table


def _print_table(table: list[dict]) -> None:
    print(f"{'threshold':>9} {'pairs':>5} {'failed':>6} {'flagged':>7} {'of them failed':>14} "
          f"{'precision':>9} {'recall':>6} {'F1':>5}")
    for r in table:
        print(f"{r['threshold']:9.2f} {r['pairs']:5d} {r['failed']:6d} {r['flagged']:7d} {r['flagged_failed']:14d} "
              f"{r['precision']:9.3f} {r['recall']:6.3f} {r['f1']:5.3f}")


def report(paths: list[str], threshold: float, plot: str | None = None) -> list[dict]:
    """Print and return each file's :func:`flag_scores` at ``threshold`` (and all files
    pooled) and the Spearman correlation of the fraction with the IoU; with ``plot``, the
    fraction against the IoU, a panel per file."""
    from scipy.stats import spearmanr

    sets = [(p, read_rows(p)) for p in paths]
    table = []
    for p, rows in sets + [("all", [r for _, rs in sets for r in rs])]:
        s = flag_scores(np.array([r["iou"] for r in rows]), np.array([r["mutual_fraction"] for r in rows]),
                        threshold)
        s["spearman"] = float(spearmanr([r["mutual_fraction"] for r in rows], [r["iou"] for r in rows])[0])
        table.append({"set": p, "threshold": threshold, **s})
        print(f"{p}: {s['pairs']} pairs, {s['failed']} under IoU {FAILED_BELOW}; {s['flagged']} warned, "
              f"{s['flagged_failed']} of them failed (precision {s['precision']:.2f}, recall {s['recall']:.2f}); "
              f"mean IoU {s['mean_iou_flagged']:.3f} warned, {s['mean_iou_others']:.3f} the others; "
              f"Spearman {s['spearman']:.2f} between the fraction and the IoU")
        flagged = [r["name"] for r in rows if r["mutual_fraction"] < threshold]
        if p != "all" and flagged:
            print("  warned: " + ", ".join(f"{r['name']} ({r['iou']:.2f})" for r in rows
                                           if r["mutual_fraction"] < threshold))
    if plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.ticker import FixedLocator, NullFormatter, PercentFormatter

        fig, axes = plt.subplots(1, len(sets), figsize=(4.2 * len(sets), 3.8), squeeze=False, sharey=True)
        for ax, (p, rows) in zip(axes[0], sets):
            x = np.array([r["mutual_fraction"] for r in rows])
            y = np.array([r["iou"] for r in rows])
            ax.scatter(x, y, s=12, c=np.where(x < threshold, "tab:red", "tab:blue"))
            ax.axvline(threshold, color="tab:red", lw=1, ls="--")
            ax.axhline(FAILED_BELOW, color="grey", lw=0.8, ls=":")
            ax.set_xscale("log")
            ax.xaxis.set_major_locator(FixedLocator([0.01, 0.02, 0.05, 0.1, 0.2, 0.5]))
            ax.xaxis.set_major_formatter(PercentFormatter(1.0, decimals=0))
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel("partial vertices in mutual pairs")
            warned = int((x < threshold).sum())
            ax.set_title(f"{p.rsplit('/', 1)[-1].removesuffix('.json')}: {len(rows)} pairs, {warned} warned",
                         fontsize=9)
        axes[0][0].set_ylabel("IoU")
        fig.tight_layout()
        fig.savefig(plot, dpi=110)
        print(f"wrote {plot}")
    return table


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--choose":
        rows = [r for p in argv[1:] for r in read_rows(p)]
        pick, table = choose(rows)
        _print_table(table)
        print(f"rule (the highest F1 for IoU < {FAILED_BELOW}, ties to the smaller, at least {MIN_F1}): {pick}")
        return 0
    if argv and argv[0] == "--report":
        import argparse

        ap = argparse.ArgumentParser()
        ap.add_argument("files", nargs="+")
        ap.add_argument("--threshold", type=float, required=True)
        ap.add_argument("--plot", default=None)
        ap.add_argument("--json", default=None)
        args = ap.parse_args(argv[1:])
        table = report(args.files, args.threshold, args.plot)
        if args.json:
            from partialmatch.bench import write_result

            write_result(args.json, {"threshold": args.threshold, "failed_below": FAILED_BELOW, "sets": table})
        return 0
    from partialmatch.bench import tuning_parser, tuning_rows, write_result
    from partialmatch.matching import PartialMatcher

    args = tuning_parser(__doc__).parse_args(argv)
    rows = tuning_rows(args, PartialMatcher.from_pretrained(args.checkpoint), pair_row)
    iou = np.array([r["iou"] for r in rows])
    print(f"{len(rows)} pairs, mean IoU {iou.mean():.4f}, {int((iou < FAILED_BELOW).sum())} under {FAILED_BELOW}")
    if args.json:
        write_result(args.json, {"dataset": args.dataset, "checkpoint": args.checkpoint,
                                 "train_of_fold": args.train_of_fold, "pairs": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
