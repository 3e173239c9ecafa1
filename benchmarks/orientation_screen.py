"""Does screening the orientations keep the search's candidates exactly?

``OrientationSearch(screen=F, screen_keep=K)`` ranks the 23 other orientations of a
searched part by their count of mutual pairs on a seeded random fraction F of each
shape's vertices (``matching.screen_subsets``, F² of each similarity pass), scores the
best K on all vertices and keeps the 4 best of those. Where the screen's best K hold
the 4 best on all vertices, the candidates, and so the whole result, are those of the
search without the screen. For every pair the default gate searches, this records
each orientation's count on all vertices and on the screens, and the summary gives,
for each F and K, in how many searched pairs the candidates are exactly the
unscreened ones, and the similarity passes it costs (in full passes)::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/orientation_screen.py --dataset shrec16-cuts \\
        --json docs/results/orientation_screen_cuts.json     # paper protocol: each pair's fold model
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/orientation_screen.py --dataset shrec16-holes pfarm \\
        --json docs/results/orientation_screen_holes_pfarm.json
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/orientation_screen.py --dataset faust-cuts --limit 40 \\
        --checkpoint cuts-fold0 --json docs/results/orientation_screen_faust.json
    .venv/bin/python benchmarks/orientation_screen.py --summarize docs/results/orientation_screen_*.json

The rule, fixed before these rows were computed: the default takes the cheapest (F, K),
in similarity passes, whose candidates are exactly the unscreened ones in every
searched pair of the four benchmarks above and in at least 95 % of the searched
training rows (``cuts-training``). The benchmarks' results are then unchanged pair for
pair, and only their time is measured again. If no (F, K) qualifies, nothing changes.

``--dataset cuts-training`` takes the searched rows of ``orientation_rescore.py``
(``--rescore docs/results/orientation_rescore_fold*.json``: each fold model's training
pairs, as stored and turned by the same seeded rotations).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


FRACTIONS = (0.25, 0.5)
KEEPS = (4, 6, 8, 10, 12, 16)
TOP = 4


def candidates(full: list[float], screen: list[float] | None, keep: int, top: int = TOP) -> list[int]:
    """The search's candidate orientations (besides the identity, best first) from the
    counts on all vertices ``full`` ``(24,)`` and, screened, on the screen ``(24,)``."""
    other = range(1, len(full))
    if screen is not None:
        other = sorted(other, key=lambda i: (-screen[i], i))[:keep]
    return sorted(other, key=lambda i: (-full[i], i))[:top]


def summarize(rows: list[dict]) -> dict:
    """Per screen ``F`` and kept count ``K``: searched rows whose candidates are exactly
    the unscreened ones, and the similarity passes per searched pair in full passes."""
    out = {}
    for f in FRACTIONS:
        for k in KEEPS:
            same = sum(candidates(r["full"], r[f"screen_{f}"], k) == candidates(r["full"], None, 0) for r in rows)
            out[f"{f}/{k}"] = {"same": same, "rows": len(rows), "passes": 1 + k + 23 * f * f}
    return out


def print_summary(summary: dict) -> None:
    print(f"{'screen/keep':>12} {'same':>9} {'passes':>7}   (without the screen: 24 passes)")
    for key, v in summary.items():
        print(f"{key:>12} {v['same']:>4}/{v['rows']:<4} {v['passes']:>7.1f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", nargs="+", default=None,
                    help="bench datasets (shrec16-cuts, shrec16-holes, pfarm, faust-cuts) or cuts-training")
    ap.add_argument("--checkpoint", default=None, help="one model for every pair (default: as partialmatch bench)")
    ap.add_argument("--rescore", nargs="+", default=None, help="cuts-training: orientation_rescore JSON files")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    ap.add_argument("--summarize", nargs="+", default=None, help="pool these JSON files' rows and print")
    args = ap.parse_args(argv)
    if args.summarize:
        rows = [r for f in args.summarize for r in json.loads(Path(f).read_text())["rows"]]
        print_summary(summarize(rows))
        return 0
    if not (args.dataset and args.json):
        ap.error("--dataset and --json are needed (or --summarize)")

    import torch
    from tqdm import tqdm

    from partialmatch.bench import checkpoint_for_pair
    from partialmatch.datasets import list_pairs, load_pairs
    from partialmatch.matching import (DEFAULT_ORIENTATION, PartialMatcher, mutual_fraction, octahedral_rotations,
                                       screen_subsets)
    from partialmatch.mesh import normalize_pair, rotated_about_centroid
    from partialmatch.training import default_split_path, load_fold_checkpoint, read_split, trained_on

    from orientation_rescore import training_turns     # the rescore rows' turns (this script's folder)

    torch.set_num_threads(args.threads)
    split = read_split(default_split_path()) if default_split_path().exists() else None
    matchers: dict[str, PartialMatcher] = {}

    def matcher(ck: str) -> PartialMatcher:
        if ck not in matchers:
            matchers[ck] = PartialMatcher.from_pretrained(ck, orientation=None)
        return matchers[ck]

    def row(m: PartialMatcher, full, part) -> dict:
        ops_f, ops_p = m.operators(full), m.operators(part)
        F_full = m.features(full, ops_f)
        Fs = [m.features(part, ops_p)]
        given = mutual_fraction(F_full, Fs[0])
        if given >= DEFAULT_ORIENTATION.gate:
            return {"searched": False, "score_given": given}
        Fs += [m.features(rotated_about_centroid(part, R), ops_p) for R in octahedral_rotations()[1:]]
        out = {"searched": True, "score_given": given, "full": [given] + [mutual_fraction(F_full, F) for F in Fs[1:]]}
        for f in FRACTIONS:
            sf, sp = screen_subsets(full.n_verts, part.n_verts, f, DEFAULT_ORIENTATION.seed)
            F_screen = F_full[sf]                       # once for the 24 orientations
            out[f"screen_{f}"] = [mutual_fraction(F_screen, F[sp]) for F in Fs]
        return out

    rows = []
    for dataset in args.dataset:
        if dataset == "cuts-training":       # the rescore rows: each fold model's training pairs
            for path in args.rescore or []:
                res = json.loads(Path(path).read_text())
                ck = res["checkpoint"]
                _, state = load_fold_checkpoint(ck)
                turn = training_turns(trained_on(state), res["seed"])
                want = {(r["name"], r["variant"]) for r in res["rows"]}
                names = sorted({n for n, _ in want})
                for pair in tqdm(load_pairs("shrec16-cuts", args.data_dir, names=names), total=len(names), desc=ck):
                    for variant in ("stored", "rotated"):
                        if (pair.name, variant) in want:
                            part = pair.part if variant == "stored" else rotated_about_centroid(pair.part,
                                                                                               turn[pair.name])
                            rows.append({"dataset": dataset, "name": pair.name, "variant": variant,
                                         "checkpoint": ck, **row(matcher(ck), pair.full, part)})
            continue
        names = list_pairs(dataset, args.data_dir)[: args.limit]
        for pair in tqdm(load_pairs(dataset, args.data_dir, names=names), total=len(names), desc=dataset):
            ck = checkpoint_for_pair(dataset, pair.name, args.checkpoint, split)
            full, part = (pair.full, pair.part) if pair.norm is not None else normalize_pair(pair.full, pair.part)[:2]
            rows.append({"dataset": dataset, "name": pair.name, "checkpoint": Path(ck).name,
                         **row(matcher(ck), full, part)})
    searched = [r for r in rows if r["searched"]]
    summary = summarize(searched)
    print(f"{len(searched)} of {len(rows)} pairs searched")
    print_summary(summary)
    Path(args.json).write_text(json.dumps({"datasets": args.dataset, "summary": summary, "rows": searched,
                                           "not_searched": [r["name"] for r in rows if not r["searched"]]},
                                          indent=1))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    from partialmatch.errors import run_script

    run_script(main)
