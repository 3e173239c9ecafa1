"""Does a rigid alignment of the part to the full shape help the xyz-input extractor?

SHREC'16 CUTS parts differ from their full shape by a non-rigid deformation, and the
best rigid rotation between a part and its ground-truth image on the full shape
(Kabsch on all ground-truth pairs) is up to 168° (median 27°). IoU falls with that
angle, which suggested aligning the pair first (issue: "rotation-invariant input,
augmentation, or aligning the pair first"). This measures, on the held-out shapes of
one fold checkpoint (the paper protocol's pairs):

* ``given``: the default pipeline on the pair as stored;
* ``oracle``: the part first rotated (about its centroid) by that ground-truth
  rotation, the best any rigid alignment could do;
* ``kabsch N``: the part rotated by the rotation that takes the consistent anchors'
  partners onto the anchors, re-matched, N times (a practical alignment).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/pose_alignment.py --checkpoint cuts-fold0 \\
        --json docs/results/pose_alignment_fold0.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def kabsch(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """The rotation ``R`` ``(3, 3)`` minimising ``Σ |R (p - p̄) - (q - q̄)|²`` for ``(n, 3)`` point sets."""
    U, _, Vt = np.linalg.svd((Q - Q.mean(0)).T @ (P - P.mean(0)))
    return U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True, help="a fold checkpoint; its held-out shapes are used")
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--iterations", type=int, default=2)
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    import torch
    from scipy.spatial.transform import Rotation
    from tqdm import tqdm

    from partialmatch.datasets import load_pairs
    from partialmatch.matching import NetworkFeatures, PartialMatcher, Prepared
    from partialmatch.metrics import region_scores
    from partialmatch.mesh import rotated_about_centroid
    from partialmatch.training import held_out, load_fold_checkpoint

    torch.set_num_threads(args.threads)
    path, state = load_fold_checkpoint(args.checkpoint)
    names = held_out(state)[:args.limit]
    matcher = PartialMatcher(NetworkFeatures(path), spread=None, region_scale=1.0, orientation=None)   # as measured, before spreading and region_scale

    def rotated(prep, R):
        """``prep`` with its part rotated by ``R`` about the part's centroid. The operators
        are intrinsic, so they and the full shape's features are kept; only the part's
        (xyz-input) features are recomputed."""
        part = rotated_about_centroid(prep.part, R)
        return Prepared(prep.full, part, prep.ops_full, prep.ops_part, prep.F_full,
                        matcher.features(part, prep.ops_part), dict(prep.seconds))

    def degrees(R):
        return float(np.degrees(Rotation.from_matrix(R).magnitude()))

    rows = []
    for pair in tqdm(load_pairs("shrec16-cuts", args.data_dir, names=names), total=len(names), desc="pairs"):
        gt, areas = pair.gt_region(), pair.full_areas
        full, part = pair.full, pair.part
        R_gt = kabsch(part.vertices, pair.corr.points(full.vertices))
        row = {"name": pair.name, "gt_angle": degrees(R_gt)}
        given = prep = matcher.prepare(full, part, normalize=False)
        row["given"] = region_scores(matcher.match_prepared(prep).region, gt, areas)["iou"]
        R = np.eye(3)
        for it in range(1, args.iterations + 1):
            anc, _ = prep.anchors(matcher.anchor_config, matcher.consistency_config)
            a = np.flatnonzero(anc.mask)
            R = kabsch(prep.part.vertices[anc.partner[a]], full.vertices[a]) @ R
            prep = rotated(given, R)
            row[f"kabsch {it}"] = region_scores(matcher.match_prepared(prep).region, gt, areas)["iou"]
            row[f"kabsch {it} angle left"] = degrees(R_gt @ R.T)
        row["oracle"] = region_scores(matcher.match_prepared(rotated(given, R_gt)).region, gt, areas)["iou"]
        rows.append(row)

    labels = ["given", *[f"kabsch {i}" for i in range(1, args.iterations + 1)], "oracle"]
    summary = {k: float(np.mean([r[k] for r in rows])) for k in labels}
    ang = np.array([r["gt_angle"] for r in rows])
    print(f"{len(rows)} held-out pairs of {path.name}; mean IoU:")
    for k in labels:
        big = [r[k] for r in rows if r["gt_angle"] >= 40]
        print(f"  {k:<10} {summary[k]:.3f}   (pairs with a ground-truth angle >= 40°: "
              f"{np.mean(big) if big else float('nan'):.3f}, n={len(big)})")
    print(f"ground-truth angle: median {np.median(ang):.1f}°, max {ang.max():.1f}°")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"checkpoint": path.name, "fold": state["fold"],
                                               "summary": summary, "pairs": rows}, indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    from partialmatch.errors import run_script

    run_script(main)
