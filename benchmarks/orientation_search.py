"""Does the orientation search (``match --orientation-search``) recover parts in another frame?

The xyz-input extractors expect the part in the full shape's upright frame. This
measures :class:`partialmatch.matching.OrientationSearch` (the part's features in the
24 octahedral orientations, keeping the one with the most mutual nearest neighbours):

* ``--dataset shrec16-cuts``: a fold checkpoint's *training* pairs (``--per-class`` of
  each class, as ``tune_consistency.py``), each part first rotated about its centroid
  by a random rotation (seeded; uniform over all rotations), so the choice to offer
  the search is made without held-out shapes. Columns: ``upright`` (the part as
  stored), ``rotated`` (rotated, no search), ``searched`` (rotated, then the search);
* ``--dataset pfarm``: the PFARM pairs as stored (their parts are in other frames):
  ``given`` and ``searched``.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/orientation_search.py --dataset shrec16-cuts \\
        --checkpoint cuts-fold0 --json docs/results/orientation_search_cuts_fold0.json
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/orientation_search.py --dataset pfarm \\
        --checkpoint cuts --json docs/results/orientation_search_pfarm.json
    # the same with --score consistent --json docs/results/orientation_search_..._consistent.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", choices=["shrec16-cuts", "pfarm"], required=True)
    ap.add_argument("--checkpoint", required=True, help="shrec16-cuts: a fold checkpoint (its training pairs)")
    ap.add_argument("--score", default="mutual", choices=["mutual", "consistent"],
                    help="OrientationSearch.score: the fraction of partial vertices in mutual pairs, or in "
                         "mutual pairs the consistency filter keeps")
    ap.add_argument("--per-class", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0, help="the random rotations of shrec16-cuts")
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    import torch
    from scipy.spatial.transform import Rotation
    from tqdm import tqdm

    from partialmatch.datasets import list_pairs, load_pairs
    from partialmatch.matching import NetworkFeatures, OrientationSearch, PartialMatcher
    from partialmatch.mesh import rotated_about_centroid
    from partialmatch.metrics import region_scores
    from partialmatch.training import checkpoint_path, load_fold_checkpoint, trained_on

    torch.set_num_threads(args.threads)
    if args.dataset == "shrec16-cuts":
        path, state = load_fold_checkpoint(args.checkpoint)
        names = trained_on(state, args.per_class)
    else:
        path, names = checkpoint_path(args.checkpoint), list_pairs("pfarm", args.data_dir)
    features = NetworkFeatures(path)
    plain = PartialMatcher(features, region_scale=1.0, orientation=None)   # as measured, before region_scale
    search = PartialMatcher(features, orientation=OrientationSearch(score=args.score), region_scale=1.0)
    rng = np.random.default_rng(args.seed)
    rows = []
    for pair in tqdm(load_pairs(args.dataset, args.data_dir, names=names), total=len(names), desc="pairs"):
        gt, areas = pair.gt_region(), pair.full_areas

        def iou(matcher, part):
            res = matcher.match(pair.full, part, normalize=False)
            return region_scores(res.region, gt, areas)["iou"], res.notes

        row = {"name": pair.name}
        part = pair.part
        if args.dataset == "shrec16-cuts":
            row["upright"], _ = iou(plain, part)
            R = Rotation.random(random_state=int(rng.integers(2 ** 31))).as_matrix()
            part = rotated_about_centroid(part, R)
            row["angle"] = float(np.degrees(Rotation.from_matrix(R).magnitude()))
            row["rotated"], _ = iou(plain, part)
        else:
            row["given"], _ = iou(plain, part)
        row["searched"], notes = iou(search, part)
        row["note"] = next((n for n in notes if n.startswith("orientation search")), None)
        rows.append(row)

    cols = ["upright", "rotated", "searched"] if args.dataset == "shrec16-cuts" else ["given", "searched"]
    summary = {k: float(np.mean([r[k] for r in rows])) for k in cols}
    print(f"{len(rows)} pairs of {args.dataset} with {path.name}; mean IoU: "
          + ", ".join(f"{k} {v:.3f}" for k, v in summary.items()))
    for r in rows:
        print(f"  {r['name']:<28} " + " ".join(f"{k} {r[k]:.3f}" for k in cols))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"dataset": args.dataset, "checkpoint": path.name, "seed": args.seed,
                                               "score": args.score,
                                               "summary": summary, "pairs": rows}, indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    from partialmatch.errors import run_script

    run_script(main)
