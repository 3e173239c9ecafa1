"""Choose the region's area (``PartialMatcher(region_scale=...)``) on pairs that are no
model's test pairs.

The default pipeline is run once per pair with ``region_scale=1`` (the region has the
part's area); its field is then cut at ``s ×`` the part's area for every ``s`` of
``--scales`` (:meth:`partialmatch.fields.NeuralField.region_at`; the fit itself does
not depend on ``s``), and each region is scored against the ground truth.

Two kinds of pairs (docs/fields.md, "A region larger than the part"):

    # the FAUST validation pairs, which no CUTS model has seen
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_region_scale.py --dataset faust-cuts \
        --checkpoint cuts-fold0 --limit 40 --json docs/results/tune_region_scale_faust_fold0.json
    # CUTS training pairs of a fold model: every other shape not in its held-out fold
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_region_scale.py --dataset shrec16-cuts \
        --checkpoint cuts-fold0 --train-of-fold 0 --limit 40 --json docs/results/tune_region_scale_cutstrain_fold0.json

Prints the mean IoU per scale (and for the pairs above / below IoU 0.8 at scale 1).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

SCALES = (0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.5)


def pair_names(dataset: str, data_dir, train_of_fold: int | None, limit: int | None) -> list[str]:
    """The pairs of ``dataset``; with ``train_of_fold`` F, every other CUTS shape outside
    fold F (the training shapes of the fold-F model, spread over the classes)."""
    from partialmatch.datasets import list_pairs
    from partialmatch.training import default_split_path, fold_names, read_split

    names = list_pairs(dataset, data_dir)
    if train_of_fold is not None:
        train = set(fold_names(read_split(default_split_path()), train_of_fold)[0])
        names = [n for n in names if n in train][::2]
    return names[:limit]


def scale_ious(matcher, pair, scales) -> dict:
    """``{"name", "iou": {scale: IoU}}`` of one pair: one fit, cut at each scale."""
    from partialmatch.fields import area_threshold
    from partialmatch.metrics import region_scores

    prep = matcher.prepare(pair.full, pair.part, normalize=pair.norm is None)
    res = matcher.match_prepared(prep)           # region_scale=1: the field cut at the part's area
    gt, areas = pair.gt_region(), pair.full_areas

    def cut(s: float) -> np.ndarray:             # as the matcher cuts at region_scale s
        return area_threshold(res.probabilities, areas, min(s * res.target_area, 1.0) * areas.sum())[0]

    return {"name": pair.name,
            "iou": {str(s): region_scores(cut(s), gt, areas)["iou"] for s in scales},
            "iou_at_1": region_scores(res.region, gt, areas)["iou"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", default="faust-cuts")
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--train-of-fold", type=int, default=None, choices=[0, 1, 2],
                    help="shrec16-cuts: the training shapes of this fold's model (every other one)")
    ap.add_argument("--limit", type=int, default=40)
    ap.add_argument("--scales", default=",".join(map(str, SCALES)))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    import torch
    from tqdm import tqdm

    from partialmatch.datasets import load_pairs
    from partialmatch.io import atomic_path
    from partialmatch.matching import PartialMatcher

    torch.set_num_threads(args.threads)
    scales = [float(s) for s in args.scales.split(",")]
    names = pair_names(args.dataset, args.data_dir, args.train_of_fold, args.limit)
    matcher = PartialMatcher.from_pretrained(args.checkpoint, region_scale=1.0)
    rows = [scale_ious(matcher, pair, scales)
            for pair in tqdm(load_pairs(args.dataset, args.data_dir, names=names), total=len(names), desc="pairs")]
    iou = np.array([[r["iou"][str(s)] for s in scales] for r in rows])
    good = iou[:, scales.index(1.0)] >= 0.8 if 1.0 in scales else np.zeros(len(rows), bool)
    means = {"all": iou.mean(0), "iou>=0.8 at 1": iou[good].mean(0) if good.any() else None,
             "iou<0.8 at 1": iou[~good].mean(0) if (~good).any() else None}
    print(f"{args.dataset}, {args.checkpoint}, {len(rows)} pairs" +
          (f" (training shapes of fold {args.train_of_fold})" if args.train_of_fold is not None else ""))
    print(f"{'pairs':<16}{'n':>4} " + " ".join(f"{s:>6.2f}" for s in scales))
    for k, v in means.items():
        if v is not None:
            n = len(rows) if k == "all" else int(good.sum() if ">=" in k else (~good).sum())
            print(f"{k:<16}{n:>4} " + " ".join(f"{x:>6.3f}" for x in v))
    if args.json:
        out = {"dataset": args.dataset, "checkpoint": args.checkpoint, "train_of_fold": args.train_of_fold,
               "scales": scales, "mean_iou": dict(zip(map(str, scales), means["all"].tolist())), "pairs": rows}
        with atomic_path(args.json) as tmp:
            Path(tmp).write_text(json.dumps(out, indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
