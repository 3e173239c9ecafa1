"""Which two-field settings to use for partial-to-partial matching, measured with
ORACLE anchors (a random ``--fraction`` of the GT overlap on both shapes) on CP2P-style
TRAINING pairs, so the field stage is judged apart from the features.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/p2p_experiments.py --folds 1,2 \
        --stride 8 --limit 12 --json docs/results/cp2p_field_sweep.json

Features are not needed (oracle anchors), so this runs without a checkpoint. With
``--checkpoint`` the anchors are the real ones (``P2PMatcher.anchors``: the default
rule, mutual pairs filtered and spread, after the default re-posing of shape 2 since
stop 31; ``--every-mutual-pair``: the mutual pairs alone, the rule before the filter and
spreading, without re-posing) on that model's features, to choose the region rule on
training pairs:

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/p2p_experiments.py --folds 1,2 \
        --stride 12 --limit 8 --variants default --checkpoint FOLD0_MODEL.pt \
        --json docs/results/cp2p_region_rule_fold0.json Every
variant sees the same anchors on the same pairs. ``--folds 1,2`` keeps the training
pairs whose two shapes are both in those CUTS folds (the fold-0 model's training
shapes), so the settings chosen here are also fair for the fold-0 test pairs.

Variants (name: field settings, λ1, λ2; the λ's are the paper's unless named):
    * ``default``: :class:`partialmatch.fields.PairConfig` as shipped;
    * ``paper/printed/*``: the paper's BCE with the printed ``h``;
    * ``paper/corrected/{area,half}``: the corrected ``h`` with either region rule;
    * ``pu*``: positive-unlabelled BCE (non-anchors down-weighted);
    * ``paper-exact``: :meth:`FieldConfig.paper` (lr 1e-4, 150 full-batch steps);
    * ``... l2=0.05/0.2``, ``... steps=200``: sensitivity of the chosen one.

``--diagnose --checkpoint M`` prints (and saves) why the anchors are what they are:
random and mutual-pair cosines, raw and centred, the ROC AUC of the similarity for
a mutual pair having both ends in the overlap, the nearest-neighbour error.

Each fit is scored under every region rule of ``RULES`` (the fields' own rule, and
``relative``: ``f ≥ ρ · median f on the anchors``), without refitting.

Stop 26, equal areas (``P2PRegionConfig.equal_area``; docs/p2p.md, table I). The rule,
written before any of its rows were computed: on the training pairs of each CUTS fold
model (the default extractors of ``bench cp2p``; ``--checkpoint cuts-foldF --folds``
the other two, ``--stride 4 --limit 24 --variants default``), ``rel0.02+min`` and
``rel0.02+mean`` are scored against ``rel0.02`` (the default). The better of the two
by the mean over the three folds' mean IoU becomes the default if it gains at least
0.005 on that mean and loses no more than 0.01 on any fold; else nothing changes.
Either way the 60 test pairs are then run once with it and reported. (It passed:
``rel0.02+min``, 0.682 → 0.691.)

Stop 26, ρ with equal areas. The rule, written after the rows above (in which
``rel0.05`` without equal areas also beat ``rel0.02``) and before any row with equal
areas at another ρ: on the same pairs and models, ``rel{0.01,0.05,0.1}+min`` against
``rel0.02+min`` (now the default); the best by the mean over the three folds replaces
ρ = 0.02 if it gains at least 0.005 on that mean and loses no more than 0.01 on any
fold; else ρ stays. The test pairs are run again only if ρ changes.

Stop 31, ρ with re-posed anchors. Re-posing shape 2 (``p2p.P2P_REPOSE``, docs/p2p.md table
K) gives more anchors, and more of them right; the best ρ has moved with the anchors
before (table B). The rule, written before its rows: on the same pairs and models
(``--checkpoint cuts-foldF --folds OTHERS --stride 4 --limit 24 --variants default``,
JSON ``cp2p_rho_repose_foldF.json``), ``rel{0.01,0.05,0.1}+min`` against ``rel0.02+min``
(the default); the best by the mean over the three folds replaces ρ = 0.02 if it gains at
least 0.005 on that mean and loses no more than 0.01 on any fold; else ρ stays
(``--verdict FILES``). The test pairs are run again only if ρ changes.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from partialmatch.fields import FieldConfig, PairConfig, TwoFields, random_anchors
from partialmatch.geometry import get_operators
from partialmatch.io import atomic_path
from partialmatch.metrics import region_scores
from partialmatch.p2p import (P2PRegionConfig, ShapeStore, default_pair_list, gt_overlap, region_from_fields,
                              tune_pairs)

#: name -> (field settings, λ1, λ2); λ1 = 10, λ2 = 0.1 are the paper's (sec. 4.5)
VARIANTS: dict[str, tuple[FieldConfig, float, float]] = {
    "default": (PairConfig().field, PairConfig().equal_weight, PairConfig().overlap_weight),
    "paper/printed/area": (FieldConfig(loss="paper", h="printed", threshold="area"), 10.0, 0.1),
    "paper/printed/half": (FieldConfig(loss="paper", h="printed", threshold="half"), 10.0, 0.1),
    "paper/corrected/area": (FieldConfig(loss="paper", h="corrected", threshold="area"), 10.0, 0.1),
    "paper/corrected/half": (FieldConfig(loss="paper", h="corrected", threshold="half"), 10.0, 0.1),
    "pu0.1/corrected/half": (FieldConfig(loss="pu", pu_weight=0.1, h="corrected", threshold="half"), 10.0, 0.1),
    "pu0.5/corrected/half": (FieldConfig(loss="pu", pu_weight=0.5, h="corrected", threshold="half"), 10.0, 0.1),
    "pu1/corrected/area": (FieldConfig(loss="pu", pu_weight=1.0, h="corrected", threshold="area"), 10.0, 0.1),
    "paper-exact": (FieldConfig.paper(), 10.0, 0.1),
    "paper/corrected/area l2=0.05": (FieldConfig(loss="paper", h="corrected", threshold="area"), 10.0, 0.05),
    "paper/corrected/area l2=0.2": (FieldConfig(loss="paper", h="corrected", threshold="area"), 10.0, 0.2),
    "paper/corrected/area steps=200": (FieldConfig(loss="paper", h="corrected", threshold="area", steps=200),
                                       10.0, 0.1),
}

#: region rules scored on each fit (partialmatch.p2p.P2PRegionConfig); ``+min``/``+mean``:
#: with ``equal_area`` (the default since stop 26 is ``rel0.02+min``), the others without
RULES = {"field": P2PRegionConfig("field", equal_area=None), "rel0.005": P2PRegionConfig("relative", 0.005, None),
         "rel0.01": P2PRegionConfig("relative", 0.01, None), "rel0.02": P2PRegionConfig("relative", 0.02, None),
         "rel0.05": P2PRegionConfig("relative", 0.05, None), "rel0.1": P2PRegionConfig("relative", 0.1, None),
         "rel0.25": P2PRegionConfig("relative", 0.25, None), "rel0.5": P2PRegionConfig("relative", 0.5, None),
         "rel0.75": P2PRegionConfig("relative", 0.75, None),
         "rel0.01+min": P2PRegionConfig("relative", 0.01, "min"),
         "rel0.02+min": P2PRegionConfig("relative", 0.02, "min"),
         "rel0.05+min": P2PRegionConfig("relative", 0.05, "min"),
         "rel0.1+min": P2PRegionConfig("relative", 0.1, "min"),
         "rel0.02+mean": P2PRegionConfig("relative", 0.02, "mean"),
         "whole": None}                      # each whole shape: the trivial baseline, for reference


def _auc(score: np.ndarray, positive: np.ndarray) -> float:
    """ROC AUC of ``score`` ``(k,)`` for the ``positive`` ``(k,)`` bool items (ties: mid-rank)."""
    from scipy.stats import rankdata

    n1 = int(positive.sum())
    n0 = len(positive) - n1
    if n1 == 0 or n0 == 0:
        return float("nan")
    r = rankdata(score)
    return float((r[positive].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


def _gt_points(pair) -> np.ndarray:
    """``(n_part, 3)``: each partial vertex's ground-truth point on the null shape (the
    origin where it has none)."""
    return np.nan_to_num(pair.corr.points(pair.full.vertices))


def diagnose(pairs, store, checkpoint: str) -> list[dict]:
    """Why the anchors are what they are, per pair, raw and centred features: the median
    cosine of 2000 random vertex pairs, the mutual pairs' similarity quantiles
    (10/50/90 %), the fraction of mutual pairs with both ends in the GT overlap, the
    ROC AUC of their similarity for being such a pair, and the median distance on the
    null shape (units of its √area = 1) between an overlap vertex's GT point and its
    nearest neighbour's."""
    from partialmatch.anchors import similarity_stats
    from partialmatch.matching import NetworkFeatures
    from partialmatch.p2p import P2PMatcher, centre_features, mutual_neighbours

    matcher = P2PMatcher(NetworkFeatures(checkpoint))
    rows = []
    for s1, s2 in pairs:
        o1, o2 = gt_overlap(store, s1, s2)
        pa, pb = store.get(s1), store.get(s2)
        prep = matcher.prepare(pa.part, pb.part, normalize=False)
        X1, X2 = _gt_points(pa), _gt_points(pb)
        row = {"name": f"{s1} {s2}"}
        for kind in ("raw", "centred"):
            F1, F2 = prep.F1.astype(np.float64), prep.F2.astype(np.float64)
            if kind == "centred":
                F1, F2 = centre_features(F1, F2)
            # chunked, as the anchors are computed: "full" = shape 1, "part" = shape 2
            st = similarity_stats(F1, F2, normalize=True, with_mass=False)
            mut = mutual_neighbours(st)
            sim = st["nn_full_sim"][mut[:, 1]].astype(np.float64)
            good = o1[mut[:, 0]] & o2[mut[:, 1]]
            rng = np.random.default_rng(0)
            r1, r2 = rng.integers(0, len(F1), 2000), rng.integers(0, len(F2), 2000)
            G1, G2 = (F / np.linalg.norm(F, axis=1, keepdims=True) for F in (F1[r1], F2[r2]))
            rand = (G1 * G2).sum(axis=1)                    # cosines of 2000 random vertex pairs
            inside = o1 & pa.corr.matched
            err = np.linalg.norm(X1 - X2[st["nn_part"]], axis=1)[inside]
            row[kind] = {"random_cos_median": float(np.median(rand)), "mutual_pairs": int(len(mut)),
                         "mutual_sim_q10_50_90": np.quantile(sim, [0.1, 0.5, 0.9]).tolist(),
                         "mutual_both_in_overlap": float(good.mean()), "auc_similarity": _auc(sim, good),
                         "nn_error_median_overlap": float(np.median(err))}
            print(f"{s1} {s2} {kind}: random cos {row[kind]['random_cos_median']:.3f}, {len(mut)} mutual, "
                  f"sim q10/50/90 {np.round(row[kind]['mutual_sim_q10_50_90'], 3)}, both in overlap "
                  f"{good.mean():.3f}, AUC {row[kind]['auc_similarity']:.3f}, NN error (overlap) "
                  f"{row[kind]['nn_error_median_overlap']:.3f}", flush=True)
        rows.append(row)
        store.forget((s1, s2))
    return rows


#: stop 31's rule: these region rules (with the default field) against the default's
RHO_DEFAULT, RHO_CANDIDATES = "default | rel0.02+min", ("default | rel0.01+min", "default | rel0.05+min",
                                                        "default | rel0.1+min")


def rho_verdict(paths: list[str]) -> str:
    """Print stop 31's rule on the runs ``paths`` (mean IoU of each candidate per run and
    over the runs) and return its pick."""
    from rules import read_sets, verdict

    per_set = read_sets(paths, RHO_DEFAULT)
    per_set = {k: v for k, v in per_set.items() if k == RHO_DEFAULT or k in RHO_CANDIDATES}
    for k, v in per_set.items():
        print(f"{k:<24} " + " ".join(f"{x:7.4f}" for x in v) + f" {sum(v) / len(v):7.4f}")
    pick = verdict(per_set, RHO_DEFAULT, 0.005, 0.01)
    print(f"rule (the best by the mean, if 0.005 above {RHO_DEFAULT} and no set 0.01 below): {pick}")
    return pick


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", default=str(default_pair_list("train")))
    ap.add_argument("--folds", default=None, help="keep pairs with both shapes in these folds, e.g. 1,2")
    ap.add_argument("--stride", type=int, default=8)
    ap.add_argument("--limit", type=int, default=12)
    ap.add_argument("--fraction", type=float, default=0.1, help="oracle anchors: this fraction of the GT overlap")
    ap.add_argument("--checkpoint", default=None,
                    help="instead of oracle anchors, the anchors of p2p_anchors (default rule) on this "
                         "checkpoint's features (use a checkpoint that TRAINED on the pairs' shapes' folds only "
                         "for tuning: e.g. fold-0 model with --folds 1,2)")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--every-mutual-pair", action="store_true",
                    help="with --checkpoint: the mutual pairs' ends as anchors, neither filtered nor spread "
                         "(the anchor rule of tables B and C in docs/p2p.md)")
    ap.add_argument("--diagnose", action="store_true",
                    help="with --checkpoint: anchor diagnostics (similarities, AUC, NN error) instead of fits")
    ap.add_argument("--json", default=None)
    ap.add_argument("--verdict", nargs="+", default=None, metavar="JSON",
                    help="instead of a run: stop 31's rule for rho with re-posed anchors on these runs (one per fold)")
    a = ap.parse_args()
    if a.verdict:
        rho_verdict(a.verdict)
        return
    torch.set_num_threads(1)
    pairs = tune_pairs(a.pairs, [int(f) for f in a.folds.split(",")] if a.folds else None, a.stride, a.limit)
    store = ShapeStore()
    if a.diagnose:
        if not a.checkpoint:
            raise SystemExit("--diagnose needs --checkpoint")
        rows = diagnose(pairs, store, a.checkpoint)
        summary = {k: {m: float(np.nanmean([r[k][m] for r in rows])) for m in  # AUC: NaN if all/none good
                       ("random_cos_median", "mutual_both_in_overlap", "auc_similarity", "nn_error_median_overlap")}
                   for k in ("raw", "centred")}
        print(json.dumps(summary, indent=1))
        if a.json:
            with atomic_path(Path(a.json)) as tmp:
                Path(tmp).write_text(json.dumps({"checkpoint": a.checkpoint, "pairs_file": a.pairs, "folds": a.folds,
                                                 "stride": a.stride, "limit": a.limit, "per_pair": rows,
                                                 "mean": summary}, indent=1))
            print(f"wrote {a.json}")
        return
    names = a.variants.split(",")
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variant(s): {unknown}")
    out: dict[str, list[dict]] = {}
    matcher = None
    if a.checkpoint:
        from partialmatch.matching import NetworkFeatures
        from partialmatch.p2p import P2PAnchorConfig, P2PMatcher

        rule = P2PAnchorConfig().every_mutual_pair() if a.every_mutual_pair else P2PAnchorConfig()
        matcher = P2PMatcher(NetworkFeatures(a.checkpoint), anchors=rule,
                             repose=None if a.every_mutual_pair else "default")
    for s1, s2 in pairs:
        o1, o2 = gt_overlap(store, s1, s2)
        if matcher is None:
            ops = [get_operators(store.get(s).part, k=15) for s in (s1, s2)]
            m1, m2 = random_anchors(o1, a.fraction, 0), random_anchors(o2, a.fraction, 1)
        else:
            prep = matcher.prepare(store.get(s1).part, store.get(s2).part, normalize=False)
            ops = [prep.ops1.truncated(15), prep.ops2.truncated(15)]
            anc = matcher.anchors(prep)[0]
            m1, m2 = anc.mask1, anc.mask2
        for n in names:
            fc, l1, l2 = VARIANTS[n]
            t = time.perf_counter()
            tf = TwoFields(PairConfig(field=fc, equal_weight=l1, overlap_weight=l2)).fit(ops[0], m1, ops[1], m2)
            sec = time.perf_counter() - t
            for rule in RULES:                   # every region rule scored on the same fit
                if RULES[rule] is None:
                    regs = (np.ones(len(o1), dtype=bool), np.ones(len(o2), dtype=bool))
                else:
                    regs = region_from_fields(tf, (m1, m2), RULES[rule])
                sc = [region_scores(r, o, np.asarray(op.mass)) for r, o, op in zip(regs, (o1, o2), ops)]
                row = {k: float(np.mean([s[k] for s in sc])) for k in ("precision", "recall", "iou")}
                row["seconds"] = sec
                out.setdefault(f"{n} | {rule}", []).append(row)
                print(f"{s1} {s2} {n} | {rule}: P {row['precision']:.3f} R {row['recall']:.3f} "
                      f"IoU {row['iou']:.3f} ({sec:.1f} s)", flush=True)
        store.forget((s1, s2))                  # free the shapes (pairs are grouped by class)
    summary = {n: {k: float(np.mean([r[k] for r in v])) for k in ("precision", "recall", "iou", "seconds")}
               for n, v in out.items()}
    what = f"anchors of {a.checkpoint}" if a.checkpoint else f"oracle anchors {a.fraction:.0%}"
    print(f"{len(pairs)} pairs of {a.pairs} (folds {a.folds or 'all'}), {what}")
    print(f"{'variant | region rule':<42} {'P':>6} {'R':>6} {'IoU':>6} {'s/fit':>6}")
    for n, v in summary.items():
        print(f"{n:<42} {v['precision']:6.3f} {v['recall']:6.3f} {v['iou']:6.3f} {v['seconds']:6.2f}")
    if a.json:
        doc = {"dataset": "cp2p training pairs", "checkpoint": a.checkpoint, "reposed": bool(matcher and matcher.repose),
               "pairs_file": a.pairs, "folds": a.folds, "stride": a.stride, "limit": a.limit,
               "pairs": [f"{x} {y}" for x, y in pairs], "fraction": None if a.checkpoint else a.fraction,
               "anchors": f"p2p_anchors on {a.checkpoint}" if a.checkpoint else "oracle",
               "variants": {n: {"field": VARIANTS[n][0].__dict__, "equal_weight": VARIANTS[n][1],
                                "overlap_weight": VARIANTS[n][2]} for n in names},
               "region_rules": {r: (RULES[r].__dict__ if RULES[r] else "whole shape") for r in RULES},
               "per_pair": out, "mean": summary, "mean_iou": {n: v["iou"] for n, v in summary.items()}}
        with atomic_path(Path(a.json)) as tmp:
            Path(tmp).write_text(json.dumps(doc, indent=1))
        print(f"wrote {a.json}")


if __name__ == "__main__":
    main()
