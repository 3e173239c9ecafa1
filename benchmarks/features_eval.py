"""Quality of per-vertex features for partial-to-full matching on SHREC'16 CUTS:
a trained DiffusionNet checkpoint against the training-free WKS.

For each held-out shape of a fold (the checkpoint's own split and fold, unless
``--fold``/``--split`` say otherwise), both shapes at their full resolution,
pair-normalised (full shape area 1):
    * features are L2-normalised per vertex; each partial vertex is matched to the
      full vertex of highest cosine similarity;
    * ``hit@5%``: the fraction of (sampled, matched) partial vertices whose predicted
      full vertex lies within 0.05 · sqrt(area) = 0.05 geodesic distance of the
      ground-truth point (the ground-truth triangle's largest-weight vertex);
      geodesics: ``potpourri3d.MeshHeatMethodDistanceSolver`` on the null shape;
    * ``hit@5%_sym``: the same, accepting the left-right symmetric ground truth
      (``.baryc_gt_sym``) too, as the SHREC'16 benchmark does;
    * ``mean_geo``: mean geodesic error (strict ground truth).
Methods: ``net`` (network features, cosine), ``netstd`` (network features with each
channel standardised by the full shape's mean and standard deviation, then cosine),
``wks``.
WKS: 100 descriptors from 100 Neumann eigenpairs of each shape
(:func:`partialmatch.descriptors.wks`, channels L2-normalised first).

Prints one line per pair and the means; writes ``--out`` (JSON).

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \\
        .venv/bin/python benchmarks/features_eval.py --checkpoint runs/fold0/model.pt \\
        --samples 300 --out runs/fold0/features_eval.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree
from tqdm import tqdm

from partialmatch.datasets import load_pairs
from partialmatch.descriptors import wks
from partialmatch.geometry import get_operators
from partialmatch.training import extract_features, fold_names, load_checkpoint, load_feature_extractor, read_split


def nearest_by_cosine(feat_part: np.ndarray, feat_full: np.ndarray) -> np.ndarray:
    """``(n_p,)`` index of the full vertex of highest cosine similarity per partial vertex."""
    a = feat_part / np.maximum(np.linalg.norm(feat_part, axis=1, keepdims=True), 1e-12)
    b = feat_full / np.maximum(np.linalg.norm(feat_full, axis=1, keepdims=True), 1e-12)
    return cKDTree(b).query(a)[1]  # unit vectors: min L2 = max cosine


def wks_features(mesh, k: int, n_descr: int) -> np.ndarray:
    ops = get_operators(mesh, k=k)
    return wks(ops.evals, ops.evecs, n_descr=n_descr)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--fold", default=None, help="held-out fold (default: the checkpoint's)")
    ap.add_argument("--split", default=None, help="split file (default: the checkpoint's split)")
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--limit", type=int, default=None, help="only the first N held-out shapes")
    ap.add_argument("--samples", type=int, default=300, help="partial vertices sampled per pair (0 = all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--k-wks", type=int, default=100)
    ap.add_argument("--n-wks", type=int, default=100)
    ap.add_argument("--threshold", type=float, default=0.05, help="fraction of sqrt(area)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    import potpourri3d as pp3d

    state = load_checkpoint(args.checkpoint)
    split = read_split(args.split) if args.split else {k: int(v) for k, v in state["split"].items()}
    fold = state["fold"] if args.fold is None else (args.fold if args.fold == "all" else int(args.fold))
    if fold == "all":
        print("checkpoint was trained on all shapes: no held-out fold; pass --fold", file=sys.stderr)
        return 2
    _, test = fold_names(split, fold)
    if args.limit:
        test = test[: args.limit]
    model = load_feature_extractor(args.checkpoint)
    rng = np.random.default_rng(args.seed)
    full_cache: dict = {}
    rows = []
    t0 = time.time()
    for pair in tqdm(load_pairs("shrec16-cuts", args.data_dir, names=test), total=len(test), file=sys.stderr,
                     desc="pairs"):
        if pair.cls not in full_cache:
            full_cache[pair.cls] = (extract_features(model, pair.full), wks_features(pair.full, args.k_wks, args.n_wks),
                                    pp3d.MeshHeatMethodDistanceSolver(pair.full.vertices, pair.full.faces))
        ff_net, ff_wks, solver = full_cache[pair.cls]
        fp_net = extract_features(model, pair.part)
        fp_wks = wks_features(pair.part, args.k_wks, args.n_wks)
        mu, sd = ff_net.mean(0), np.maximum(ff_net.std(0), 1e-12)
        pred = {"net": nearest_by_cosine(fp_net, ff_net), "wks": nearest_by_cosine(fp_wks, ff_wks),
                "netstd": nearest_by_cosine((fp_net - mu) / sd, (ff_net - mu) / sd)}
        gt = pair.corr.nearest_vertex()
        gts = pair.corr_sym.nearest_vertex() if pair.corr_sym is not None else gt
        ok = np.flatnonzero((gt >= 0) & (gts >= 0))
        if 0 < args.samples < len(ok):
            idx = np.sort(rng.choice(ok, args.samples, replace=False))
        else:
            idx = ok
        err = {m: np.empty(len(idx)) for m in pred}
        err_sym = {m: np.empty(len(idx)) for m in pred}
        for j, i in enumerate(idx):
            d = solver.compute_distance(int(gt[i]))
            ds = d if gts[i] == gt[i] else solver.compute_distance(int(gts[i]))
            for m, p in pred.items():
                err[m][j] = d[p[i]]
                err_sym[m][j] = min(d[p[i]], ds[p[i]])
        thr = args.threshold  # sqrt(area) = 1 after normalisation
        row = {"name": pair.name, "n_part": pair.part.n_verts, "n_samples": int(len(idx))}
        for m in pred:
            row[f"{m}_hit"] = float((err[m] <= thr).mean())
            row[f"{m}_hit_sym"] = float((err_sym[m] <= thr).mean())
            row[f"{m}_mean_geo"] = float(err[m].mean())
        rows.append(row)
        print(f"{pair.name:28s} net hit {row['net_hit']:.3f} (sym {row['net_hit_sym']:.3f})  "
              f"wks hit {row['wks_hit']:.3f} (sym {row['wks_hit_sym']:.3f})", file=sys.stderr)
    summary = {k: float(np.mean([r[k] for r in rows])) for k in rows[0] if k.startswith(("net_", "wks_", "netstd_"))}
    result = {"checkpoint": str(args.checkpoint), "epoch": state["epoch"], "fold": fold, "n_pairs": len(rows),
              "samples_per_pair": args.samples, "seed": args.seed, "threshold": args.threshold,
              "k_wks": args.k_wks, "n_wks": args.n_wks, "wall_s": round(time.time() - t0, 1),
              "mean": summary, "pairs": rows}
    print(json.dumps({k: v for k, v in result.items() if k != "pairs"}, indent=1))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
