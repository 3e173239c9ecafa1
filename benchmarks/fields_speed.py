"""Speed of one neural-field fit against its accuracy (docs/fields.md, "Speed").

One fit = the default loss (positive-unlabelled BCE + normalised area term, area
threshold) on a 10k-vertex SHREC'16 null shape, anchors = 10% of the GT region of a
CUTS part, 150 Adam steps. Variants differ only in how a step is computed: full batch
or a stratified vertex sample per step, float32 or bfloat16 autocast. The LBO basis is
computed before timing (it is cached and shared by all fits on a shape).

    OMP_NUM_THREADS=2 python benchmarks/fields_speed.py --threads 2 --json docs/results/fields_speed.json

Prints one markdown table: median seconds per fit, mean IoU, mean |ΔIoU| against the
full-batch float32 fit on the same anchors.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    ap.add_argument("--pairs", type=int, default=7, help="number of 10k-vertex classes (shape_1 of each; max 7)")
    ap.add_argument("--repeats", type=int, default=2, help="timed fits per pair and variant (median reported)")
    ap.add_argument("--fraction", type=float, default=0.1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    import torch
    from tqdm import tqdm

    from partialmatch.datasets import list_pairs, load_pairs
    from partialmatch.fields import FieldConfig, NeuralField, random_anchors, region_scores
    from partialmatch.geometry import get_operators
    from partialmatch.mesh import total_area

    torch.set_num_threads(args.threads)
    names = [n for n in list_pairs("shrec16-cuts", args.data_dir) if n.endswith("_shape_1") and "wolf" not in n]
    names = names[: args.pairs]
    D = FieldConfig()
    variants = {
        "full batch, float32 (reference)": D.with_(batch=None, bf16=False),
        "full batch, bf16": D.with_(batch=None, bf16=True),
        "batch 4096, float32": D.with_(batch=4096, bf16=False),
        "batch 2048, float32": D.with_(batch=2048, bf16=False),
        "batch 1024, float32": D.with_(batch=1024, bf16=False),
        "batch 4096, bf16": D.with_(batch=4096, bf16=True),
        "batch 2048, bf16": D.with_(batch=2048, bf16=True),
        "batch 1024, bf16": D.with_(batch=1024, bf16=True),
        "batch 2048, bf16, 100 steps": D.with_(batch=2048, bf16=True, steps=100),
    }
    rows = {v: {"iou": [], "seconds": []} for v in variants}
    for pair in tqdm(load_pairs("shrec16-cuts", args.data_dir, names=names), total=len(names), desc="pairs"):
        gt = pair.gt_region()
        ops = get_operators(pair.full, k=D.k)
        anchors = random_anchors(gt, args.fraction, seed=0)
        ta = total_area(pair.part)
        NeuralField(D.with_(steps=5)).fit(ops, anchors, ta)           # warm-up (allocator, kernels)
        for v, cfg in variants.items():
            ts = []
            for _ in range(args.repeats):
                est = NeuralField(cfg).fit(ops, anchors, ta)
                ts.append(est.fit_seconds_)
            rows[v]["seconds"].append(float(np.median(ts)))
            rows[v]["iou"].append(region_scores(est.region_, gt, pair.full_areas)["iou"])
    ref = np.array(rows["full batch, float32 (reference)"]["iou"])
    table = {}
    print(f"\n{len(names)} pairs ({', '.join(names)}), {ops.evecs.shape[0]}-vertex full shapes, "
          f"{args.fraction:.0%} anchors, torch threads = {args.threads}\n")
    print("| variant | s / fit (median) | mean IoU | mean abs ΔIoU vs reference | max abs ΔIoU |")
    print("|---|---|---|---|---|")
    for v, r in rows.items():
        iou = np.array(r["iou"])
        d = np.abs(iou - ref)
        table[v] = {"seconds_per_fit": float(np.median(r["seconds"])), "iou": float(iou.mean()),
                    "mean_abs_delta_iou": float(d.mean()), "max_abs_delta_iou": float(d.max()),
                    "per_pair_iou": iou.tolist(), "per_pair_seconds": r["seconds"]}
        print(f"| {v} | {table[v]['seconds_per_fit']:.3f} | {iou.mean():.4f} | {d.mean():.4f} | {d.max():.4f} |")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"threads": args.threads, "pairs": names, "fraction": args.fraction,
                                               "torch": torch.__version__, "variants": table}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
