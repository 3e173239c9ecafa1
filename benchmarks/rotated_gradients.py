"""Are the orientation search's features the same with the part's own gradient
operators reused for every rotation (stop 33) as with each rotation's own?

    .venv/bin/python benchmarks/rotated_gradients.py --results docs/results/bench_shrec16_cuts.json \
        --json docs/results/rotated_gradients_cuts.json

A rotation about the centroid moves the tangent frames with the part
(:func:`partialmatch.geometry.tangent_frames`), so each rotation's gradient operators
are the part's own up to rounding. Since stop 33 the search
(``matching._rotated_features``) gets them once per part instead of once per rotation:
23 gradient operators fewer to compute (or read from the cache, and keep there) for
each searched part. The matrices differ in the last bits, so the features might too.
For every pair the benchmark run ``--results`` searched (its rows' notes), this script
extracts the part's features in each of the 23 other orientations both ways, with the
checkpoint that run used for the pair, and counts the orientations whose features
differ in any bit, and by how much at most (relative to the largest feature): where
none differ, the search, and so the whole match, is the same as before. Prints and
saves the counts per pair.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", required=True, help="a partialmatch bench JSON (shrec16-cuts, shrec16-holes, pfarm)")
    ap.add_argument("--method", default="lbo", help="whose rows' notes tell the searched pairs (default lbo)")
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    import torch
    from tqdm import tqdm

    from partialmatch.bench import checkpoint_for_pair, write_result
    from partialmatch.datasets import load_pairs
    from partialmatch.geometry import get_gradient_operators
    from partialmatch.matching import NetworkFeatures, PartialMatcher, octahedral_rotations
    from partialmatch.mesh import normalize_pair, rotated_about_centroid
    from partialmatch.training import default_split_path, read_split
    from timing_compare import searched

    torch.set_num_threads(args.threads)
    ref = json.loads(Path(args.results).read_text())
    dataset = ref["dataset"]
    names = [r["name"] for r in ref["pairs"] if args.method in r["methods"] and searched(r, args.method)]
    given = ref.get("settings", {}).get("checkpoint")
    split = read_split(default_split_path()) if dataset == "shrec16-cuts" else None
    matchers: dict[str, PartialMatcher] = {}
    rows = []
    for pair in tqdm(load_pairs(dataset, args.data_dir, names=names), total=len(names), desc="searched pairs"):
        ckpt = checkpoint_for_pair(dataset, pair.name, given, split)
        m = matchers.setdefault(ckpt, PartialMatcher(NetworkFeatures(ckpt)))
        full, part, _ = normalize_pair(pair.full, pair.part)
        part = m.coarsened(full, part)[0]                    # as the matcher matches it
        ops = m.operators(part)
        rotations = octahedral_rotations()
        gradients = get_gradient_operators(rotated_about_centroid(part, rotations[0]))
        t_own = t_reused = 0.0
        differ, worst = [], 0.0
        for i, R in enumerate(rotations[1:], start=1):
            moved = rotated_about_centroid(part, R)
            t = time.perf_counter()
            own = m.features(moved, ops, gradients=get_gradient_operators(moved, cache=False))
            t_own += time.perf_counter() - t
            t = time.perf_counter()
            reused = m.features(moved, ops, gradients=gradients)
            t_reused += time.perf_counter() - t
            if not np.array_equal(own, reused):
                differ.append(i)
                worst = max(worst, float(np.abs(own - reused).max() / np.abs(own).max()))
        rows.append({"name": pair.name, "checkpoint": Path(ckpt).name, "n_part": part.n_verts,
                     "rotations": len(rotations) - 1, "differ": differ, "max_relative_difference": worst,
                     "seconds_own": t_own, "seconds_reused": t_reused})
    total, bad = sum(r["rotations"] for r in rows), sum(len(r["differ"]) for r in rows)
    for r in rows:
        print(f"{r['name']:<32} {r['n_part']:>6} vertices  {len(r['differ']):>2} of {r['rotations']} differ "
              f"(by at most {r['max_relative_difference']:.1e} of the largest feature)  "
              f"{r['seconds_own']:.2f} s with own operators computed, {r['seconds_reused']:.2f} s reused")
    print(f"{dataset}: {len(rows)} searched pairs, {bad} of {total} rotations with other features; "
          f"{np.mean([r['seconds_own'] for r in rows]) if rows else float('nan'):.2f} s against "
          f"{np.mean([r['seconds_reused'] for r in rows]) if rows else float('nan'):.2f} s per part for the "
          "23 feature passes (own operators computed, not read from the cache)")
    if args.json:
        write_result(args.json, {"dataset": dataset, "results": args.results, "threads": args.threads,
                                 "pairs": len(rows), "rotations": total, "differ": bad, "rows": rows})
    return 0


if __name__ == "__main__":
    from partialmatch.errors import run_script
    run_script(main)
