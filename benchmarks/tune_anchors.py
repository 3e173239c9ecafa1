"""Choose the anchor rule on training shapes only (issue: "c tuned on training folds only").

For a fold checkpoint (trained with fold F held out), the pairs are CUTS shapes of the
*other* two folds — the ones the model trained on — so nothing about the held-out
fold is used. Each pair's operators and features are computed once; every anchor
rule is then scored alone (anchors = region) and with the default LBO field.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_anchors.py \
        --checkpoint src/partialmatch/checkpoints/diffusionnet_shrec16_cuts_fold0.pt \
        --per-class 2 --json docs/results/tune_anchors_fold0.json

Prints one table (mean area-weighted precision / recall / IoU and anchors per pair).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

#: the rules compared: the paper's literal reading, softmax over L2-normalised
#: features at several temperatures and thresholds, mutual nearest neighbours
RULES = {
    "paper (raw, tau 1, c 0.02)": dict(rule="softmax", normalize=False, tau=1.0, c=0.02),
    "softmax norm tau 0.1 c 0.2": dict(rule="softmax", normalize=True, tau=0.1, c=0.2),
    "softmax norm tau 0.1 c 0.5": dict(rule="softmax", normalize=True, tau=0.1, c=0.5),
    "softmax norm tau 0.1 c 1.0": dict(rule="softmax", normalize=True, tau=0.1, c=1.0),
    "softmax norm tau 0.05 c 0.5": dict(rule="softmax", normalize=True, tau=0.05, c=0.5),
    "mnn (cosine)": dict(rule="mnn", normalize=True),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True, help="a fold checkpoint; its training shapes are used")
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--per-class", type=int, default=2, help="training shapes per class (default 2)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    import torch
    from tqdm import tqdm

    from partialmatch.anchors import AnchorConfig
    from partialmatch.datasets import load_pairs
    from partialmatch.matching import NetworkFeatures, PartialMatcher
    from partialmatch.metrics import region_scores
    from partialmatch.training import load_fold_checkpoint, trained_on

    torch.set_num_threads(args.threads)
    _, state = load_fold_checkpoint(args.checkpoint)
    names = trained_on(state, args.per_class)

    matcher = PartialMatcher(NetworkFeatures(args.checkpoint), spread=None,   # the rules' own anchors
                             region_scale=1.0, orientation=None)     # as measured, before region_scale
    rows = []
    for pair in tqdm(load_pairs("shrec16-cuts", args.data_dir, names=names), total=len(names), desc="pairs"):
        gt, areas = pair.gt_region(), pair.full_areas
        prep = matcher.prepare(pair.full, pair.part, normalize=pair.norm is None)
        row = {"name": pair.name, "rules": {}}
        for label, kw in RULES.items():
            cfg = AnchorConfig(**kw)
            alone = matcher.match_prepared(prep, anchors=cfg, field=None)
            fitted = matcher.match_prepared(prep, anchors=cfg)
            row["rules"][label] = {"anchors": region_scores(alone.region, gt, areas),
                                   "field": region_scores(fitted.region, gt, areas),
                                   "n_anchors": int(alone.anchors.sum())}
        rows.append(row)

    def mean(label, what, key):
        return float(np.mean([r["rules"][label][what][key] for r in rows]))

    print(f"{len(rows)} training pairs of fold checkpoint {Path(args.checkpoint).name} (held-out fold {state['fold']})")
    print(f"{'rule':<30} {'anchors P':>9} {'R':>6} {'IoU':>6} {'#':>6} | {'+field P':>8} {'R':>6} {'IoU':>6}")
    summary = {}
    for label in RULES:
        s = {w: {k: mean(label, w, k) for k in ("precision", "recall", "iou")} for w in ("anchors", "field")}
        s["n_anchors"] = float(np.mean([r["rules"][label]["n_anchors"] for r in rows]))
        summary[label] = s
        print(f"{label:<30} {s['anchors']['precision']:>9.3f} {s['anchors']['recall']:>6.3f} "
              f"{s['anchors']['iou']:>6.3f} {s['n_anchors']:>6.0f} | {s['field']['precision']:>8.3f} "
              f"{s['field']['recall']:>6.3f} {s['field']['iou']:>6.3f}")
    best = max(summary, key=lambda k: summary[k]["field"]["iou"])
    print(f"best with the field: {best}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"checkpoint": Path(args.checkpoint).name, "fold": state["fold"],
                                               "rules": RULES, "summary": summary, "best": best, "pairs": rows},
                                              indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    from partialmatch.errors import run_script

    run_script(main)
