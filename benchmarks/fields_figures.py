"""Figures of docs/fields.md (cf. paper Figs. 1, 2 and 8), on the PFARM SMPL shape.

    OMP_NUM_THREADS=1 python benchmarks/fields_figures.py --out docs/img

* ``fields_fig1_eigenvectors.png`` — LBO eigenvectors φ1..φ8 (φ0 is constant);
* ``fields_fig2_lbo_vs_rff.png`` — φ1..φ4 (top) beside four RFF channels sin(2π bⱼᵀp)
  (bottom, σ of the default config);
* ``fields_fig8_fits.png`` — GT region of three PFARM parts and the fields fitted to it
  with complete labels (xyz, RFF, LBO; same MLP and optimiser), IoU in the titles.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def _upright(mesh):
    """SMPL is y-up; matplotlib's vertical axis is z: (x, y, z) -> (x, -z, y)."""
    V = mesh.vertices
    return mesh.with_vertices(np.stack([V[:, 0], -V[:, 2], V[:, 1]], axis=1))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--out", default="docs/img")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    import torch

    from partialmatch.datasets import load_pairs
    from partialmatch.fields import FieldConfig, embed, represent_config, NeuralField, region_scores
    from partialmatch.geometry import get_operators
    from partialmatch.viz import plot_mesh_grid

    torch.set_num_threads(1)
    out = Path(args.out)
    pairs = list(load_pairs("pfarm", args.data_dir))
    full = pairs[0].full
    up = _upright(full)
    view = (10.0, -90.0)
    ops = get_operators(full, k=15)

    panels = []
    for i in range(1, 9):
        v = ops.evecs[:, i]
        r = float(np.abs(v).max())
        panels.append((up, v, f"φ{i}", -r, r))
    print(plot_mesh_grid(panels, out / "fields_fig1_eigenvectors.png", ncols=4, view=view,
                         suptitle="LBO eigenvectors φ1..φ8 (cotangent, Neumann) on the PFARM SMPL shape"))

    cfg = FieldConfig(embedding="rff", seed=args.seed)
    R = embed(cfg, full.vertices, None, ops.mass)
    panels = []
    for i in range(1, 5):
        v = ops.evecs[:, i]
        r = float(np.abs(v).max())
        panels.append((up, v, f"LBO φ{i}", -r, r))
    for j in range(4):
        panels.append((up, R[:, j], f"RFF sin(2π b{j + 1}ᵀp), σ={cfg.rff_sigma:g}", -1.0, 1.0))
    print(plot_mesh_grid(panels, out / "fields_fig2_lbo_vs_rff.png", ncols=4, view=view,
                         suptitle="LBO eigenvectors (top) vs random Fourier features (bottom)"))

    panels = []
    for pair in pairs[:3]:
        gt = pair.gt_region()
        panels.append((up, gt.astype(float), f"GT {pair.name}", 0.0, 1.0))
        for emb in ("xyz", "rff", "lbo"):
            est = NeuralField(represent_config(emb, seed=args.seed)).fit(ops if emb == "lbo" else full, gt)
            iou = region_scores(est.region_, gt, pair.full_areas)["iou"]
            panels.append((up, est.probabilities_, f"{emb.upper()} field, IoU {iou:.3f}", 0.0, 1.0))
    print(plot_mesh_grid(panels, out / "fields_fig8_fits.png", ncols=4, view=view, cmap="viridis",
                         suptitle="Fields fitted to the complete GT region (values f in [0, 1])"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
