"""Why do the worst pairs fail? Flips, wrong anchors, or features?

Takes a ``partialmatch bench`` JSON of a partial-to-full data set (``shrec16-cuts``,
``shrec16-holes``, ``pfarm``), picks its ``--worst`` N and ``--best`` N pairs by the main
method's IoU, and reruns each with the checkpoint the bench uses by default (for
CUTS the fold checkpoint that did not train on it, the paper's protocol) and the
default pipeline, printing per pair:

* ``raw ok`` / ``kept ok``: the fraction of the similarity rule's anchors, and of those
  the consistency filter keeps, whose partner's true image lies within 0.1 (Euclidean,
  units of sqrt(full area)) of the anchor — are there right anchors to keep at all?
* ``kept in``: the fraction of the kept anchors that lie in the ground-truth region — a
  region can be right from anchors that lie in it but away from their partners' images;
* ``sim gt`` / ``sim map``: the mean cosine similarity of each partial vertex's feature
  with the full shape's feature at its true image, and at its image under the returned
  map — do the features see the part where it truly lies?
* ``err gt`` / ``err sym``: the map's mean Euclidean error against the ground truth and
  against the left–right symmetric ground truth (``.baryc_gt_sym``; SHREC'16 only) — a
  flip has ``err sym`` far below ``err gt``.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/failure_analysis.py docs/results/bench_shrec16_cuts.json \\
        --worst 17 --best 10 --json docs/results/failure_analysis_cuts.json
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/failure_analysis.py docs/results/bench_pfarm_shrec16_cuts_all.json \\
        --worst 5 --best 0 --json docs/results/failure_analysis_pfarm.json

``--region-scale`` (default the matcher's) sets the region rule of the ``iou`` column
only; the anchors and the map do not depend on it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

NEAR = 0.1   # an anchor is right when its partner's true image is this close (units of sqrt(full area))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bench_json", help="a `partialmatch bench shrec16-cuts` JSON")
    ap.add_argument("--method", default=None, help="rank by this method's IoU (default: the JSON's main method)")
    ap.add_argument("--worst", type=int, default=20)
    ap.add_argument("--best", type=int, default=10)
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--region-scale", default=None, metavar="S|LOW,HIGH",
                    help="the region's area / the part's, as `match --region-scale` (default the matcher's)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    import torch
    from tqdm import tqdm

    from partialmatch.bench import checkpoint_for_pair
    from partialmatch.datasets import load_pairs
    from partialmatch.matching import NetworkFeatures, PartialMatcher, region_scale_option, unit_rows
    from partialmatch.metrics import anchor_accuracy, region_scores
    from partialmatch.training import default_split_path, read_split

    region_scale = region_scale_option(args.region_scale)
    torch.set_num_threads(args.threads)
    bench = json.loads(Path(args.bench_json).read_text())
    dataset = bench["dataset"]
    method = args.method or bench["main_method"]
    ranked = sorted(bench["pairs"], key=lambda r: r["methods"][method]["iou"])
    chosen = {r["name"]: "worst" for r in ranked[:args.worst]}
    chosen.update({r["name"]: "best" for r in ranked[len(ranked) - args.best:] if args.best > 0})
    split = read_split(default_split_path()) if dataset == "shrec16-cuts" else None
    matchers: dict[str, PartialMatcher] = {}
    rows = []
    for pair in tqdm(load_pairs(dataset, args.data_dir, names=sorted(chosen)), total=len(chosen), desc="pairs"):
        ckpt = checkpoint_for_pair(dataset, pair.name, None, split)
        m = matchers.setdefault(ckpt, PartialMatcher(NetworkFeatures(ckpt), region_scale=region_scale))
        prep = m.prepare(pair.full, pair.part, normalize=pair.norm is None)
        res = m.match_prepared(prep)
        X, gt = prep.full.vertices, pair.corr.nearest_vertex()
        gt_region = pair.gt_region()
        row = {"name": pair.name, "group": chosen[pair.name], "checkpoint": ckpt,
               "iou": region_scores(res.region, gt_region, pair.full_areas)["iou"]}
        for label, cc in (("raw", None), ("kept", m.consistency_config)):
            anc, _ = prep.anchors(m.anchor_config, cc)
            a = np.flatnonzero(anc.mask)
            row[f"{label}_anchors"] = int(len(a))
            row[f"{label}_ok"] = anchor_accuracy(X, a, anc.partner[a], gt, NEAR) if len(a) else 0.0
            if label == "kept":
                row["kept_in"] = float(gt_region[a].mean()) if len(a) else 0.0
        Ff, Fp = unit_rows(prep.F_full), unit_rows(prep.F_part)
        row["sim_gt"] = float(np.mean((Ff[gt] * Fp).sum(1)))
        row["sim_map"] = float(np.mean((Ff[res.map] * Fp).sum(1)))
        row["err_gt"] = float(np.mean(np.linalg.norm(X[res.map] - X[gt], axis=1)))
        sym = pair.corr_sym.nearest_vertex() if pair.corr_sym is not None else None
        row["err_sym"] = float(np.mean(np.linalg.norm(X[res.map] - X[sym], axis=1))) if sym is not None else None
        rows.append(row)

    cols = ("iou", "raw_ok", "kept_ok", "kept_in", "sim_gt", "sim_map", "err_gt", "err_sym")
    print(f"{'pair':<26} {'group':<6} " + " ".join(f"{c:>8}" for c in cols))
    for r in sorted(rows, key=lambda r: r["iou"]):
        print(f"{r['name']:<26} {r['group']:<6} " + " ".join(
            f"{r[c]:>8.3f}" if r[c] is not None else f"{'-':>8}" for c in cols))
    summary = {}
    for g in ("worst", "best"):
        sel = [r for r in rows if r["group"] == g]
        if sel:
            summary[g] = {c: (float(np.mean([r[c] for r in sel if r[c] is not None]))
                              if any(r[c] is not None for r in sel) else None) for c in cols}
            summary[g]["pairs"] = len(sel)
            summary[g]["flips"] = int(sum(r["err_sym"] is not None and r["err_sym"] < 0.5 * r["err_gt"] for r in sel))
            print(f"mean of the {len(sel)} {g}: " + ", ".join(f"{c} {summary[g][c]:.3f}" for c in cols
                                                               if summary[g][c] is not None)
                  + f"; flips (err sym < half err gt): {summary[g]['flips']}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"bench": args.bench_json, "dataset": dataset, "method": method,
                                               "near": NEAR, "region_scale": list(region_scale),
                                               "summary": summary, "pairs": rows}, indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    from partialmatch.errors import run_script

    run_script(main)
