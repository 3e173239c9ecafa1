"""Which score should the orientation search rank its candidates by?

The gated search (``OrientationSearch``) keeps the orientation in which the most partial
vertices are in mutual nearest-neighbour pairs. On CUTS that count often prefers a
wrong orientation (docs/status.md). This runs the whole default pipeline for the
identity and the ``--top`` best other orientations by that count, and records for each
candidate its IoU and several scores that need no ground truth:

* ``mutual``: the fraction of partial vertices in mutual pairs (the current score);
* ``wks``: the mean cosine similarity of the wave kernel signatures of each partial
  vertex and of its image under the pipeline's map (intrinsic, so independent of the
  frame the network saw);
* ``distortion``: minus the mean difference of graph distances between 64
  farthest-point samples of the part and between their images, over the mean of the
  former (a wrong placement is not an isometry);
* ``level``: minus ``|log(area of the field's level set / the part's area)|`` (a sure
  field's level set has the part's area);
* ``kept``: the fraction of the mutual-pair anchors that the consistency filter keeps;
* ``reversal``: minus the fraction of small sample triangles whose orientation the map
  reverses (``anchors.map_reversal``: a mirror-image placement scores near −1).

Rows are the fold checkpoint's *training* pairs, never its test pairs: every training
pair as stored that the gate searches (``stored``), and ``--rotated-per-class`` of
them per class turned by a seeded random rotation (``rotated``). Rows are appended to
``JSON.partial.jsonl`` as they finish, and a rerun resumes from them::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/orientation_rescore.py --checkpoint cuts-fold0 \\
        --json docs/results/orientation_rescore_fold0.json      # likewise cuts-fold1, cuts-fold2
    .venv/bin/python benchmarks/orientation_rescore.py --summarize docs/results/orientation_rescore_fold*.json

The summary also gives each score with a margin for turning the part (:func:`choose`):
the second rule of docs/status.md chose the default's ``distortion`` at margin 2 there.

``--screen F`` ranks the other orientations by their count on a seeded random fraction
F of each shape's vertices (``OrientationSearch.screen``: ``F²`` of each similarity
pass), then takes the ``--top`` of them through the pipeline as before. It is a speed
setting, judged by a rule fixed before its rows were computed: screening at F = 0.25
becomes the default if the default's choice (``distortion`` at margin 2) on its rows
loses at most 0.005 mean IoU on all searched rows of the three folds against the rows
without screening, and at most 0.01 on either kind (stored, turned at random); if it
fails, F = 0.5 is judged by the same rule, and if that fails too nothing changes (F =
0.25 passed, 0.683 → 0.688, but lost 0.007 on the CUTS test folds and was not kept:
docs/status.md)::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/orientation_rescore.py --checkpoint cuts-fold0 --screen 0.25 \
        --json docs/results/orientation_rescore_screen0.25_fold0.json      # likewise folds 1, 2; 0.5

``--summarize … --fewer`` also gives the default's choice when only the identity and
the ``N`` best others by the mutual count (``OrientationSearch.top = N``) go through the
anchors, for N = 3, 2, 1, from the same rows (each dropped candidate saves its anchors,
about 1 s of a searched pair). A speed setting too, under a rule fixed before this
summary was first printed (stop 25): the smallest N whose choice loses at most 0.005
mean IoU on all 75 rows against N = 4, and at most 0.01 on either kind, may become the
default, once the benchmarks have been run with it; if none passes, nothing changes.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

SCORES = ("mutual", "wks", "distortion", "level", "kept", "reversal")


def training_turns(names: list[str], seed: int) -> dict[str, np.ndarray]:
    """The seeded random rotation ``(3, 3)`` of each of a fold model's training pairs
    ``names`` (its ``rotated`` rows; uniform over all rotations)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    return {n: Rotation.random(random_state=int(rng.integers(2 ** 31))).as_matrix() for n in names}


def candidate_scores(prep, res, W_full: np.ndarray, W_part: np.ndarray, rule, consistency) -> dict[str, float]:
    """The scores of one candidate orientation (see the module's docstring)."""
    from partialmatch.anchors import map_distortion, map_reversal
    from partialmatch.matching import mutual_fraction, unit_rows
    from partialmatch.mesh import total_area

    pmap = res.map
    ok = pmap >= 0
    wf, wp = unit_rows(W_full), unit_rows(W_part)
    wks = float(np.sum(wp[ok] * wf[pmap[ok]], axis=1).mean()) if ok.any() else -1.0
    target = total_area(prep.part)
    level_area = float(prep.ops_full.mass[res.probabilities >= 0.5].sum())
    level = -abs(np.log(max(level_area, 1e-12) / target))
    raw, _ = prep.anchors(rule, None)
    kept, _ = prep.anchors(rule, consistency)
    return {"mutual": mutual_fraction(prep.F_full, prep.F_part, stats=prep.similarity), "wks": wks,
            "distortion": -map_distortion(prep.full, prep.part, pmap), "level": float(level),
            "kept": float(kept.mask.sum() / max(raw.mask.sum(), 1)),
            "reversal": -map_reversal(prep.full, prep.part, pmap)}


#: the margins of the second rule (runs/or/RULE.txt, docs/status.md): turn only when the
#: best other candidate is at least this much better than the part as given
MARGINS = {"mutual": (1.0, 1.25, 1.5, 2.0, 3.0), "distortion": (1.0, 1.25, 1.5, 2.0), "veto": (1.0, 1.25, 1.5, 2.0)}
#: the third rule's thresholds: ``reversal@T`` drops the candidates reversing more than ``T``
#: of their triangles, then distortion at margin 2 (:func:`choose`)
MARGINS["reversal"] = (0.4, 0.5)


def choose(row: dict, score: str, margin: float | None = None) -> dict:
    """The candidate of ``row`` that ``score`` ranks first (ties: the earlier). With a
    ``margin``, the best other candidate replaces the part as given only if it is
    ``margin`` × better: ``mutual`` at least ``margin`` × the identity's, ``distortion``
    at most the identity's / ``margin``; ``veto``: the best other by ``mutual``, only if
    its distortion is at most the identity's / ``margin``; ``reversal`` (``margin`` is
    then a threshold ``T``): the candidates whose map reverses more than ``T`` of its
    triangles are dropped (all dropped: none is), then ``distortion`` at margin 2 among
    the rest, or with no margin if the part as given was dropped."""
    from partialmatch.matching import best_other

    cands = row["candidates"]
    if margin is None:
        return max(cands, key=lambda c: (c["scores"][score], -cands.index(c)))
    if score == "reversal":
        kept = [c for c in cands if not -c["scores"]["reversal"] > margin] or cands     # nan: kept
        if kept[0] is not cands[0]:       # the part as given dropped: the least distorted of the rest
            return min(kept, key=lambda c: (-c["scores"]["distortion"], kept.index(c)))
        if len(kept) == 1:
            return kept[0]
        cands, score, margin = kept, "distortion", 2.0
    distortion = [-c["scores"]["distortion"] for c in cands]
    if score == "distortion":
        best, turn = best_other(distortion, margin, lower=True)
    else:                                 # "mutual", or "veto": the best by mutual, if it distorts less
        best, turn = best_other([c["scores"]["mutual"] for c in cands], margin if score == "mutual" else 1.0)
        if score == "veto":
            turn &= best_other([distortion[0], distortion[best]], margin, lower=True)[1]
    return cands[best] if turn else cands[0]


def summarize(rows: list[dict]) -> dict:
    out = {}
    for variant in ("stored", "rotated", "all"):
        sel = [r for r in rows if variant == "all" or r["variant"] == variant]
        if not sel:
            continue
        entry = {"rows": len(sel), "identity": float(np.mean([r["candidates"][0]["iou"] for r in sel])),
                 "oracle": float(np.mean([max(c["iou"] for c in r["candidates"]) for r in sel]))}
        for s in SCORES:
            entry[s] = float(np.mean([choose(r, s)["iou"] for r in sel]))
        for s, margins in MARGINS.items():
            for m in margins:
                entry[f"{s}@{m:g}"] = float(np.mean([choose(r, s, m)["iou"] for r in sel]))
        out[variant] = entry
    return out


def fewer_candidates(rows: list[dict], keep: int) -> list[dict]:
    """``rows`` with only the identity and the first ``keep`` other candidates (the
    rows hold them best first by the mutual count, as the search passes them on)."""
    return [{**r, "candidates": r["candidates"][:1 + keep]} for r in rows]


def print_fewer(rows: list[dict], tops: tuple[int, ...] = (4, 3, 2, 1)) -> dict:
    """The default's choice (distortion at margin 2, :func:`summarize`'s
    ``distortion@2``) with ``top`` candidates besides the identity, per kind of row;
    printed and returned ``{top: {kind: mean IoU}}``."""
    out = {top: {k: e["distortion@2"] for k, e in summarize(fewer_candidates(rows, top)).items()} for top in tops}
    kinds = list(out[tops[0]])
    print("the default's choice (distortion@2) with fewer candidates through the anchors")
    print(f"{'top':>5} " + " ".join(f"{k:>8}" for k in kinds))
    for top in tops:
        print(f"{top:>5} " + " ".join(f"{out[top][k]:>8.3f}" for k in kinds))
    return out


def print_summary(summary: dict) -> None:
    cols = ("identity",) + SCORES + ("oracle",)
    print("mean IoU of the candidate each score picks")
    print(f"{'rows':>8} {'n':>4} " + " ".join(f"{c:>10}" for c in cols))
    for variant, e in summary.items():
        print(f"{variant:>8} {e['rows']:>4} " + " ".join(f"{e[c]:>10.3f}" for c in cols))
    print("with a margin for turning the part (see choose())")
    print(f"{'':>16} " + " ".join(f"{v:>8}" for v in summary))
    for key in (k for k in next(iter(summary.values())) if "@" in k):
        print(f"{key:>16} " + " ".join(f"{summary[v][key]:>8.3f}" for v in summary))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", help="a fold checkpoint (its training pairs)")
    ap.add_argument("--top", type=int, default=4, help="candidates besides the identity, best by the mutual count")
    ap.add_argument("--gate", type=float, default=0.05, help="stored pairs: only those scoring below this")
    ap.add_argument("--screen", type=float, default=None,
                    help="OrientationSearch.screen: rank the other orientations on this fraction of each "
                         "shape's vertices (the candidates' anchors still use all of them)")
    ap.add_argument("--rotated-per-class", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0, help="the random rotations")
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    ap.add_argument("--summarize", nargs="+", default=None, help="pool these JSON files' rows and print")
    ap.add_argument("--fewer", action="store_true",
                    help="with --summarize: also the default's choice with 3, 2 and 1 candidates besides the identity")
    args = ap.parse_args(argv)

    if args.summarize:
        rows = [r for f in args.summarize for r in json.loads(Path(f).read_text())["rows"]]
        print_summary(summarize(rows))
        if args.fewer:
            print_fewer(rows)
        return 0
    if not (args.checkpoint and args.json):
        ap.error("--checkpoint and --json are needed (or --summarize)")

    import torch
    from tqdm import tqdm

    from partialmatch.bench import append_row, finished_rows
    from partialmatch.datasets import load_pairs
    from partialmatch.matching import (NetworkFeatures, OrientationSearch, PartialMatcher, Prepared, WKSFeatures,
                                       orientation_candidates)
    from partialmatch.mesh import rotated_about_centroid
    from partialmatch.metrics import region_scores
    from partialmatch.training import load_fold_checkpoint, trained_on

    torch.set_num_threads(args.threads)
    _, state = load_fold_checkpoint(args.checkpoint)
    names = trained_on(state)
    rotate = set(trained_on(state, args.rotated_per_class))
    matcher = PartialMatcher(NetworkFeatures(args.checkpoint), orientation=None)
    wks = WKSFeatures()
    settings = {"checkpoint": args.checkpoint, "top": args.top, "gate": args.gate, "scores": list(SCORES),
                "rotated_per_class": args.rotated_per_class, "seed": args.seed, "screen": args.screen}
    partial, finished = finished_rows(args.json, True, settings=settings, key=lambda r: (r["name"], r["variant"]))
    rows, done = list(finished.values()), set(finished)
    turn = training_turns(names, args.seed)
    for pair in tqdm(load_pairs("shrec16-cuts", args.data_dir, names=names), total=len(names), desc="pairs"):
        variants = [v for v in (("stored", "rotated") if pair.name in rotate else ("stored",))
                    if (pair.name, v) not in done]
        if not variants:
            continue
        gt, full = pair.gt_region(), pair.full
        ops_f = matcher.operators(full)
        F_full, W_full = matcher.features(full, ops_f), wks(full, ops_f)
        for variant in variants:
            part = pair.part if variant == "stored" else rotated_about_centroid(pair.part, turn[pair.name])
            ops_p = matcher.operators(part)
            mutual, kept = orientation_candidates(matcher.features, full, part, ops_p, F_full,
                                                  OrientationSearch(gate=args.gate, screen=args.screen), top=args.top)
            if len(kept) == 1:           # scored at least the gate as given: not searched
                row = {"name": pair.name, "variant": variant, "searched": False, "score_given": float(mutual[0])}
                rows.append(row)
                append_row(partial, row, settings)
                continue
            W_part = wks(part, ops_p)
            cands = []
            for i, F, st in kept:
                prep = Prepared(full, part, ops_f, ops_p, F_full, F, {}, similarity=st)
                res = matcher.match_prepared(prep)
                cands.append({"rotation": i, "iou": region_scores(res.region, gt, pair.full_areas)["iou"],
                              "scores": candidate_scores(prep, res, W_full, W_part, matcher.anchor_config,
                                                         matcher.consistency_config)})
            row = {"name": pair.name, "variant": variant, "searched": True, "score_given": float(mutual[0]),
                   "mutual_all": mutual.tolist(), "candidates": cands}
            rows.append(row)
            append_row(partial, row, settings)
    searched = [r for r in rows if r.get("searched")]
    summary = summarize(searched) if searched else {}
    print(f"{args.checkpoint}: {len(searched)} searched rows (the identity and {args.top} candidates each)")
    if summary:
        print_summary(summary)
    Path(args.json).write_text(json.dumps({"checkpoint": args.checkpoint, "top": args.top, "gate": args.gate,
                                           "seed": args.seed, "screen": args.screen, "summary": summary, "rows": searched,
                                           "not_searched": [r for r in rows if not r.get("searched")]}, indent=1))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    from partialmatch.errors import run_script

    run_script(main)
