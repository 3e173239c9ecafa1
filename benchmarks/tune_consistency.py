"""Choose the anchors' consistency filter (and check the field settings) on training shapes only.

For a fold checkpoint (fold F held out), the pairs are CUTS shapes of the other two
folds (the model's training shapes; ``--per-class`` of each class, the lowest shape
numbers), so nothing of the held-out fold is used. Operators and features are
computed once per pair; each variant then runs anchors → (filter) → LBO field:

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_consistency.py --checkpoint cuts-fold0 \\
        --json docs/results/tune_consistency_fold0.json

Variants: no filter (every mutual-nearest-neighbour anchor), the filter
(:class:`partialmatch.anchors.ConsistencyConfig`) at several ``sigma``/``slack``, and
the field's area weight raised from 0.1 to 1 with and without the filter, other field
settings with the filter (LBO ``k``, the weight of unlabelled vertices, the RFF field), and the
ZoomOut-refined feature map's image added to the anchors
(:class:`partialmatch.fmaps.ZoomOutConfig`), without and with the filter, and the
filtered anchors spread over the part by geodesic multilateration
(:class:`partialmatch.anchors.SpreadConfig`; 16 or 32 landmarks, with or without a
residual bound, in one or two rounds; every other variant does not spread). ``--variants``
picks some (labels separated by semicolons). Prints the
mean area-weighted precision / recall / IoU per variant and writes per-pair rows.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

FILTER = dict(sigma=0.02, slack=10.0)   # the chosen filter (the default ConsistencyConfig)

#: name -> (ConsistencyConfig overrides or None for no filter, FieldConfig overrides, ZoomOut refinement,
#:          SpreadConfig overrides (one round unless they say) or None for no spreading)
VARIANTS = {
    "no filter": (None, {}, False, None),
    "no filter, ZoomOut image added": (None, {}, True, None),
    "sigma 0.02, slack 1": (dict(sigma=0.02, slack=1.0), {}, False, None),
    "sigma 0.02, slack 3": (dict(sigma=0.02, slack=3.0), {}, False, None),
    "sigma 0.01, slack 3": (dict(sigma=0.01, slack=3.0), {}, False, None),
    "sigma 0.02, slack 10": (FILTER, {}, False, None),
    "no filter, area weight 1": (None, dict(area_weight=1.0), False, None),
    "sigma 0.02, slack 10, area weight 1": (FILTER, dict(area_weight=1.0), False, None),
    "sigma 0.02, slack 10, ZoomOut image added": (FILTER, {}, True, None),
    "sigma 0.02, slack 10, LBO k 8": (FILTER, dict(k=8), False, None),
    "sigma 0.02, slack 10, LBO k 30": (FILTER, dict(k=30), False, None),
    "sigma 0.02, slack 10, unlabelled weight 0.03": (FILTER, dict(pu_weight=0.03), False, None),
    "sigma 0.02, slack 10, unlabelled weight 0.3": (FILTER, dict(pu_weight=0.3), False, None),
    "sigma 0.02, slack 10, RFF field": (FILTER, dict(embedding="rff"), False, None),
    "sigma 0.02, slack 10, spread 16 landmarks": (FILTER, {}, False, dict(landmarks=16)),
    "sigma 0.02, slack 10, spread 32 landmarks": (FILTER, {}, False, {}),
    "sigma 0.02, slack 10, spread 16, residual 0.04": (FILTER, {}, False, dict(landmarks=16, max_residual=0.04)),
    "sigma 0.02, slack 10, spread 32, residual 0.04": (FILTER, {}, False, dict(max_residual=0.04)),
    "sigma 0.02, slack 10, spread 32, residual 0.08": (FILTER, {}, False, dict(max_residual=0.08)),
    "sigma 0.02, slack 10, spread 32, RFF field": (FILTER, dict(embedding="rff"), False, {}),
    "sigma 0.02, slack 10, spread 32, 2 rounds": (FILTER, {}, False, dict(rounds=2)),
    "sigma 0.02, slack 10, spread 32, 3 rounds": (FILTER, {}, False, dict(rounds=3)),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True, help="a fold checkpoint (file or shipped name)")
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--per-class", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--variants", default=None, help="variant labels separated by semicolons (default: all)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    labels = list(VARIANTS) if args.variants is None else args.variants.split(";")
    unknown = [k for k in labels if k not in VARIANTS]
    if unknown:
        print(f"error: unknown variant(s) {unknown}; known: {list(VARIANTS)}", file=sys.stderr)
        return 2
    variants = {k: VARIANTS[k] for k in labels}

    import torch
    from tqdm import tqdm

    from partialmatch.anchors import ConsistencyConfig, SpreadConfig
    from partialmatch.datasets import load_pairs
    from partialmatch.fields import FieldConfig
    from partialmatch.fmaps import ZoomOutConfig
    from partialmatch.matching import NetworkFeatures, PartialMatcher
    from partialmatch.metrics import region_scores
    from partialmatch.training import load_fold_checkpoint, trained_on

    torch.set_num_threads(args.threads)
    path, state = load_fold_checkpoint(args.checkpoint)
    names = trained_on(state, args.per_class)
    matcher = PartialMatcher(NetworkFeatures(path), region_scale=1.0, orientation=None)   # as measured, before region_scale
    rows = []
    for pair in tqdm(load_pairs("shrec16-cuts", args.data_dir, names=names), total=len(names), desc="pairs"):
        gt, areas = pair.gt_region(), pair.full_areas
        prep = matcher.prepare(pair.full, pair.part, normalize=pair.norm is None)
        row = {"name": pair.name, "variants": {}}
        for label, (cons, field, zoom, spread) in variants.items():
            res = matcher.match_prepared(prep, field=FieldConfig(**field), refine=ZoomOutConfig() if zoom else None,
                                         consistency=None if cons is None else ConsistencyConfig(**cons),
                                         spread=None if spread is None else SpreadConfig(**{"rounds": 1, "landmarks": 32, **spread})   # the defaults when measured)
            s = region_scores(res.region, gt, areas)
            s["anchors"], s["anchor_precision"] = int(res.anchors.sum()), float(gt[res.anchors].mean())
            row["variants"][label] = s
        rows.append(row)

    def mean(label, key):
        return float(np.mean([r["variants"][label][key] for r in rows]))

    keys = ("precision", "recall", "iou", "anchor_precision", "anchors")
    summary = {label: {k: mean(label, k) for k in keys} for label in variants}
    print(f"{len(rows)} training pairs of {path.name} (held-out fold {state['fold']})")
    print(f"{'variant':<38} {'P':>6} {'R':>6} {'IoU':>6} {'anchor P':>9} {'#':>6}")
    for label, s in summary.items():
        print(f"{label:<38} {s['precision']:>6.3f} {s['recall']:>6.3f} {s['iou']:>6.3f} "
              f"{s['anchor_precision']:>9.3f} {s['anchors']:>6.0f}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"checkpoint": path.name, "fold": state["fold"],
                                               "variants": {k: list(v) for k, v in variants.items()},
                                               "summary": summary, "pairs": rows}, indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    from partialmatch.errors import run_script

    run_script(main)
