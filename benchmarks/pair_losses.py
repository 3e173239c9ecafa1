"""Per-pair training losses of a checkpoint, worst first: to find what makes a run diverge.

    OMP_NUM_THREADS=1 python benchmarks/pair_losses.py runs/faust_hks_diverged/model.pt \
        --dataset faust-cuts --top 8

For every pair of the data set (prepared as in training: decimated, same settings as
the checkpoint's), without augmentation: the loss the training step sees (spectral +
matching), the spectral loss alone, and the mean squared magnitude of the partial
shape's spectral feature coefficients (``mean diag(B Bᵀ)``, the scale the
functional-map regulariser ``lam`` competes with).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np
import torch


def main(argv=None) -> int:
    from partialmatch.datasets import list_pairs
    from partialmatch.fmaps import FMapConfig, FMapLayer, spectral_coefficients
    from partialmatch.layers import input_features
    from partialmatch.training import TrainConfig, _model_from_state, load_checkpoint, pair_loss, prepare_pairs

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint")
    ap.add_argument("--dataset", default=None, help="default: the checkpoint's")
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    state = load_checkpoint(a.checkpoint)
    net = _model_from_state(state, a.checkpoint)
    tc = TrainConfig(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in state["train_config"].items()
                        if k in TrainConfig.__dataclass_fields__})
    fc = FMapConfig(**state["fmap_config"])
    dataset = a.dataset or state["dataset"]
    names = list_pairs(dataset, a.data_dir)[: a.limit]
    data = prepare_pairs(dataset, names, a.data_dir, net.cfg, fc, tc, progress=True)
    fmap = FMapLayer(fc)
    rows = []
    with torch.no_grad():
        for p in data:
            fp = net(input_features(p.part, net.cfg), p.part)
            B = spectral_coefficients(p.part.evecs[:, :fc.k_partial], p.part.mass, fp)
            rows.append({"pair": p.name, "loss": float(pair_loss(net, fmap, p, tc)),
                         "spectral": float(pair_loss(net, fmap, p, replace(tc, match_weight=0.0))),
                         "feature_scale": float(torch.diagonal(B @ B.T).mean())})
    rows.sort(key=lambda r: -r["loss"])
    print(f"{a.checkpoint} (epoch {state['epoch']}) on {dataset}: {len(rows)} pairs, median loss "
          f"{np.median([r['loss'] for r in rows]):.4g}, median feature scale {np.median([r['feature_scale'] for r in rows]):.4g}")
    print(f"{'pair':<28} {'loss':>12} {'spectral':>12} {'feature scale':>14}")
    for r in rows[: a.top]:
        print(f"{r['pair']:<28} {r['loss']:>12.4g} {r['spectral']:>12.4g} {r['feature_scale']:>14.4g}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"checkpoint": a.checkpoint, "epoch": state["epoch"], "dataset": dataset, "pairs": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
