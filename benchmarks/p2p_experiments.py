"""Which two-field settings to use for partial-to-partial matching, measured with
ORACLE anchors (a random 10 % of the GT overlap on both shapes) on CP2P-style
TRAINING pairs, so the field stage is judged apart from the features.

    OMP_NUM_THREADS=1 python benchmarks/p2p_experiments.py --stride 60 --limit 4 \
        --json docs/results/cp2p_field_sweep.json

Features are not needed (oracle anchors), so this runs without a checkpoint.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np
import torch

from partialmatch.fields import FieldConfig, PairConfig, TwoFields, random_anchors
from partialmatch.geometry import get_operators
from partialmatch.metrics import region_scores
from partialmatch.p2p import ShapeStore, default_pair_list, gt_overlap, read_pair_list

VARIANTS = {
    # (fields.PairConfig default) paper BCE, printed h, region by mean soft area
    "paper/printed/area": FieldConfig(loss="paper", h="printed", threshold="area"),
    "paper/printed/half": FieldConfig(loss="paper", h="printed", threshold="half"),
    "paper/corrected/area": FieldConfig(loss="paper", h="corrected", threshold="area"),
    "pu0.1/corrected/half": FieldConfig(loss="pu", pu_weight=0.1, h="corrected", threshold="half"),
    "pu0.5/corrected/half": FieldConfig(loss="pu", pu_weight=0.5, h="corrected", threshold="half"),
    "pu1/corrected/half": FieldConfig(loss="pu", pu_weight=1.0, h="corrected", threshold="half"),
    "pu1/printed/half": FieldConfig(loss="pu", pu_weight=1.0, h="printed", threshold="half"),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", default=str(default_pair_list("train")))
    ap.add_argument("--stride", type=int, default=60)
    ap.add_argument("--limit", type=int, default=4)
    ap.add_argument("--fraction", type=float, default=0.1)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    torch.set_num_threads(1)
    pairs = read_pair_list(a.pairs)[:: a.stride][: a.limit]
    store = ShapeStore()
    names = a.variants.split(",")
    out = {n: [] for n in names}
    for s1, s2 in pairs:
        o1, o2 = gt_overlap(store, s1, s2)
        ops = [get_operators(store.get(s).part, k=15) for s in (s1, s2)]
        m1, m2 = random_anchors(o1, a.fraction, 0), random_anchors(o2, a.fraction, 1)
        for n in names:
            tf = TwoFields(replace(PairConfig(), field=VARIANTS[n])).fit(ops[0], m1, ops[1], m2)
            iou = [region_scores(r, o, np.asarray(op.mass))["iou"] for r, o, op in zip(tf.regions_, (o1, o2), ops)]
            out[n].append(float(np.mean(iou)))
            print(f"{s1} {s2} {n}: IoU {np.mean(iou):.3f}", flush=True)
    summary = {n: float(np.mean(v)) for n, v in out.items()}
    for n, v in summary.items():
        print(f"{n:<24} mean IoU {v:.3f}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"pairs": [f"{x} {y}" for x, y in pairs], "fraction": a.fraction, "per_pair": out,
                       "mean_iou": summary}, fh, indent=1)


if __name__ == "__main__":
    main()
