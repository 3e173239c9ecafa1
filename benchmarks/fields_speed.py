"""Speed of one neural-field fit against its accuracy (docs/fields.md, "Speed").

One fit = the default loss (positive-unlabelled BCE + normalised area term, area
threshold) on a 10k-vertex SHREC'16 null shape, anchors = 10% of the GT region of a
CUTS part. Variants differ in how a step is computed (full batch or a stratified
vertex sample per step, float32 or bfloat16 autocast) and in the number of Adam steps.
The reference is the full-batch float32 fit with 150 steps (the fit the issue's 1 s
target is stated against). The LBO basis is computed before timing (it is cached and
shared by all fits on a shape). CPU seconds (``time.process_time``) are reported beside
wall seconds: on a machine whose cores are busy with other jobs the wall time is
inflated by waiting, the single-thread CPU time is not.

    OMP_NUM_THREADS=1 python benchmarks/fields_speed.py --threads 1 --repeats 1 --json docs/results/fields_speed.json

Prints one markdown table: median (over pairs) CPU and wall seconds per fit, mean IoU, the change of
the mean IoU and the mean / max per-pair |ΔIoU| against the reference on the same anchors.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    ap.add_argument("--pairs", type=int, default=7, help="number of 10k-vertex classes (shape_1 of each; max 7)")
    ap.add_argument("--repeats", type=int, default=1, help="timed fits per pair and variant (their median per pair)")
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
    ref_label = "full batch, float32, 150 steps (reference)"
    variants = {
        ref_label: D.with_(batch=None, bf16=False, steps=150),
        "full batch, float32, 100 steps": D.with_(batch=None, bf16=False, steps=100),
        "full batch, bf16, 100 steps": D.with_(batch=None, bf16=True, steps=100),
        "batch 2048, float32, 150 steps (first-round default)": D.with_(batch=2048, bf16=False, steps=150),
        "batch 2048, float32, 100 steps": D.with_(batch=2048, bf16=False, steps=100),
        "batch 1024, float32, 100 steps": D.with_(batch=1024, bf16=False, steps=100),
        "batch 512, float32, 100 steps": D.with_(batch=512, bf16=False, steps=100),
        "batch 2048, bf16, 100 steps": D.with_(batch=2048, bf16=True, steps=100),
        "batch 1024, bf16, 100 steps": D.with_(batch=1024, bf16=True, steps=100),
        "batch 1024, float32, 60 steps, lr 5e-3": D.with_(batch=1024, bf16=False, steps=60, lr=5e-3),
    }
    variants[f"default (FieldConfig(): batch {D.batch}, {'bf16' if D.bf16 else 'float32'}, {D.steps} steps)"] = D
    rows = {v: {"iou": [], "seconds": [], "cpu_seconds": []} for v in variants}
    for pair in tqdm(load_pairs("shrec16-cuts", args.data_dir, names=names), total=len(names), desc="pairs"):
        gt = pair.gt_region()
        ops = get_operators(pair.full, k=D.k)
        anchors = random_anchors(gt, args.fraction, seed=0)
        ta = total_area(pair.part)
        NeuralField(D.with_(steps=5)).fit(ops, anchors, ta)           # warm-up (allocator, kernels)
        for v, cfg in variants.items():
            ts, cs = [], []
            for _ in range(args.repeats):
                c0 = time.process_time()
                est = NeuralField(cfg).fit(ops, anchors, ta)
                cs.append(time.process_time() - c0)
                ts.append(est.fit_seconds_)
            rows[v]["seconds"].append(float(np.median(ts)))
            rows[v]["cpu_seconds"].append(float(np.median(cs)))
            rows[v]["iou"].append(region_scores(est.region_, gt, pair.full_areas)["iou"])
    ref = np.array(rows[ref_label]["iou"])
    table = {}
    load = os.getloadavg()
    print(f"\n{len(names)} pairs ({', '.join(names)}), {ops.evecs.shape[0]}-vertex full shapes, "
          f"{args.fraction:.0%} anchors, torch threads = {args.threads}, load average at the end "
          f"{load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} on {os.cpu_count()} cores\n")
    print("| variant | CPU s / fit (median) | wall s / fit (median) | mean IoU | ΔIoU of the mean vs reference "
          "| mean abs ΔIoU | max abs ΔIoU |")
    print("|---|---|---|---|---|---|---|")
    for v, r in rows.items():
        iou = np.array(r["iou"])
        d = np.abs(iou - ref)
        table[v] = {"cpu_seconds_per_fit": float(np.median(r["cpu_seconds"])),
                    "seconds_per_fit": float(np.median(r["seconds"])), "iou": float(iou.mean()),
                    "delta_mean_iou": float(iou.mean() - ref.mean()),
                    "mean_abs_delta_iou": float(d.mean()), "max_abs_delta_iou": float(d.max()),
                    "config": repr(variants[v]), "per_pair_iou": iou.tolist(), "per_pair_seconds": r["seconds"],
                    "per_pair_cpu_seconds": r["cpu_seconds"]}
        print(f"| {v} | {table[v]['cpu_seconds_per_fit']:.3f} | {table[v]['seconds_per_fit']:.3f} | {iou.mean():.4f} "
              f"| {iou.mean() - ref.mean():+.4f} | {d.mean():.4f} | {d.max():.4f} |")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"threads": args.threads, "pairs": names, "fraction": args.fraction,
                                               "repeats": args.repeats, "load_average_end": load, "cpu_count": os.cpu_count(),
                                               "reference": ref_label,
                                               "torch": torch.__version__, "variants": table}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
