"""Partial-to-partial matching (paper sec. 4.4) and a CP2P-style benchmark.

Two partial shapes ``X1``, ``X2`` of one class; the task is the overlap: the part of
``X1`` that is also in ``X2`` and vice versa. Pipeline:

1. per-vertex features ``F1`` ``(n1, d)``, ``F2`` ``(n2, d)`` (DiffusionNet or WKS);
2. **anchor rule** (the paper leaves it open; ours): ``P = F1 F2ᵀ`` with the features
   L2-normalised per vertex (cosine similarity; optionally centred first,
   :class:`P2PAnchorConfig`); a pair ``(i, j)`` is *mutual* when ``j`` is ``i``'s most
   similar vertex on ``X2`` and ``i`` is ``j``'s most similar vertex on ``X1``. Both
   ends of every mutual pair (whose similarity is ``≥ threshold``, if one is set) are
   anchors (``m1[i] = m2[j] = True``). Centring and threshold were chosen on
   CP2P-style TRAINING pairs (``docs/p2p.md``): neither by default. If fewer than
   ``min_anchors`` mutual pairs pass, the ``min_anchors`` most similar mutual pairs
   are kept instead (then, if there are not
   even that many, the most similar one-sided nearest neighbours are added), and the
   result says so in ``notes``. Then partial-to-full's geometric-consistency filter
   of the pairs (``P2PAnchorConfig.consistency``, σ 0.02 / slack 1) and spreading of
   each shape's anchors by geodesic multilateration from them
   (``P2PAnchorConfig.spread``, residual ≤ 0.04; :func:`spread_p2p_anchors`); alone
   the filter lowered the IoU on training pairs, with spreading both raised it
   (docs/p2p.md, tables E and F);
3. two intrinsic (LBO) neural fields fitted jointly,
   ``L = BCE₁ + BCE₂ + λ1 (area₁ − area₂)² − λ2 (area₁ + area₂)``, λ1 = 10, λ2 = 0.1,
   α = 5 (:class:`partialmatch.fields.TwoFields`, paper sec. 4.4/4.5);
4. the two regions (one per shape), by :class:`P2PRegionConfig`: by default
   ``relative`` — ``f ≥ ρ · median(f on the anchors)`` per shape (chosen on training
   pairs, ``benchmarks/p2p_experiments.py``, docs/p2p.md), then both cut to one area,
   the smaller of the two (``P2PRegionConfig.equal_area``; not in the paper).

CP2P-style pairs (Attaiki et al. 2021 use 300 same-class SHREC'16 CUTS pairs with
10–90 % overlap; their list is not public): :func:`make_pairs` builds them from
the SHREC'16 ground truth, :func:`overlap_masks` gives the ground-truth overlap on
both shapes. Definition: let ``R2`` = :func:`partialmatch.correspondence.gt_region`
of shape 2 on the null shape (geometric, tolerance 0.5 × the null shape's mean edge
length). Vertex ``v`` of shape 1 is in the overlap when the barycentric weights of
its ground-truth point on the null shape that fall on vertices of ``R2`` sum to
``≥ ½`` (a vertex match counts fully); symmetric for shape 2. Unmatched vertices
are never in the overlap.

Pair lists are text files, one pair a line: two shape names separated by
whitespace; ``#`` starts a comment; blank lines are skipped
(:func:`partialmatch.datasets.cp2p.read_pair_list`, re-exported here). The overlap
ground truth itself lives in :mod:`partialmatch.correspondence`.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Iterable, Literal

import numpy as np

from partialmatch.anchors import (ConsistencyConfig, Distances, SpreadConfig, consistent_subset, map_distortion,
                                  pair_distances, similarity_stats, spread_image)
from partialmatch.correspondence import overlap_masks, transfer_region  # noqa: F401 (transfer_region re-exported)
from partialmatch.datasets.cp2p import (SPLITS_DIR, default_pair_list, read_pair_list,  # noqa: F401 (re-exported)
                                        write_pair_list)
from partialmatch.errors import CheckpointError, DatasetError, PartialMatchError
from partialmatch.fields import PairConfig, TwoFields, area_threshold, random_anchors
from partialmatch.geometry import Operators, WorkerSlot, get_operators
from partialmatch.io import atomic_path
from partialmatch.matching import DEFAULT_MAX_VERTS, RePose, repose_for, repose_option
from partialmatch.mesh import Mesh, area_centroid, decimated_nearest, rotated, total_area, vertex_areas
from partialmatch.metrics import region_scores

#: CP2P (Attaiki et al. 2021): overlap between 10 % and 90 % of each shape's area
OVERLAP_RANGE = (0.1, 0.9)
#: CP2P: 300 pairs, 80/20 train/test
DEFAULT_N_PAIRS = 300
DEFAULT_TEST_FRACTION = 0.2
#: published CP2P test IoU (paper Table 4): ours (the paper) and DPFM
PAPER_IOU = 0.643
DPFM_IOU = 0.430


# ----------------------------------------------------------------------------- overlap ground truth


def overlap_fractions(part1: Mesh, o1: np.ndarray, part2: Mesh, o2: np.ndarray) -> tuple[float, float]:
    """Area fraction of each shape inside its overlap mask."""
    a1 = vertex_areas(part1.vertices, part1.faces)
    a2 = vertex_areas(part2.vertices, part2.faces)
    return float(a1[o1].sum() / a1.sum()), float(a2[o2].sum() / a2.sum())


def _shape_fold(split: dict[str, int] | None, a: str, b: str) -> int | None:
    """The fold of both shapes when they share one, else ``None``."""
    if split is None or a not in split or b not in split or split[a] != split[b]:
        return None
    return int(split[a])


def make_pairs(data_dir=None, seed: int = 0, n_pairs: int = DEFAULT_N_PAIRS,
               test_fraction: float = DEFAULT_TEST_FRACTION, overlap_range: tuple[float, float] = OVERLAP_RANGE,
               split: dict[str, int] | None = None, progress: bool = True) -> dict:
    """CP2P-style pairs from SHREC'16 CUTS.

    All same-class pairs ``(a, b)`` (``a`` before ``b`` in the data set order) whose GT
    overlap covers a fraction of each shape's area inside ``overlap_range`` are
    candidates; ``n_pairs`` of them are drawn with ``seed``. The test set
    (``round(test_fraction · n_pairs)`` pairs) is drawn only from candidates whose two
    shapes lie in the SAME fold of ``split`` (the CUTS 3-fold split), so that every test
    pair is fair for one fold checkpoint (the one that held that fold out); the train
    set is drawn from the remaining candidates.

    Returns ``{"train": [(a, b)...], "test": [...], "fractions": {(a, b): (f1, f2)},
    "folds": {(a, b): fold or None}, "n_candidates": int, "n_same_class": int}``.
    """
    from tqdm import tqdm

    from partialmatch.datasets import load_pairs

    rng = np.random.default_rng([seed, 77])
    shapes = {}
    regions = {}
    for p in tqdm(load_pairs("shrec16-cuts", data_dir), desc="GT regions", disable=not progress, unit="shape"):
        shapes[p.name] = p
        regions[p.name] = p.gt_region()
    names = list(shapes)
    fractions, folds = {}, {}
    n_same = 0
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            pa, pb = shapes[a], shapes[b]
            if pa.cls != pb.cls:
                continue
            n_same += 1
            o1, o2 = overlap_masks(pa.full, pa.part, pa.corr, pb.part, pb.corr, regions=(regions[a], regions[b]))
            f = overlap_fractions(pa.part, o1, pb.part, o2)
            if all(overlap_range[0] <= x <= overlap_range[1] for x in f):
                fractions[(a, b)] = f
                folds[(a, b)] = _shape_fold(split, a, b)
    cands = list(fractions)
    n_total = min(n_pairs, len(cands))
    n_test = int(round(test_fraction * n_total))
    same_fold = [c for c in cands if folds[c] is not None]
    test_idx = rng.permutation(len(same_fold))[: min(n_test, len(same_fold))]
    test = sorted(same_fold[i] for i in test_idx)
    rest = [c for c in cands if c not in set(test)]
    train_idx = rng.permutation(len(rest))[: n_total - len(test)]
    train = sorted(rest[i] for i in train_idx)
    order = {n: i for i, n in enumerate(names)}
    key = lambda ab: (order[ab[0]], order[ab[1]])  # noqa: E731
    return {"train": sorted(train, key=key), "test": sorted(test, key=key), "fractions": fractions,
            "folds": folds, "n_candidates": len(cands), "n_same_class": n_same}


def write_default_lists(out_dir: str | os.PathLike = SPLITS_DIR, data_dir=None, seed: int = 0,
                        n_pairs: int = DEFAULT_N_PAIRS, progress: bool = True) -> list[Path]:
    """Run :func:`make_pairs` and write ``cp2p_seed{seed}_{train,test}.txt`` plus
    ``cp2p_seed{seed}_test_fold{f}.txt`` (the test pairs with both shapes in fold ``f``)."""
    from partialmatch.training import default_split_path, read_split

    split = read_split(default_split_path())
    res = make_pairs(data_dir, seed=seed, n_pairs=n_pairs, split=split, progress=progress)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    head = (f"CP2P-style SHREC'16 CUTS pairs, partialmatch.p2p.make_pairs(seed={seed}, n_pairs={n_pairs})\n"
            f"overlap in [{OVERLAP_RANGE[0]}, {OVERLAP_RANGE[1]}] of each shape's area; "
            f"{res['n_candidates']} of {res['n_same_class']} same-class pairs qualify\n"
            "test pairs: both shapes in one fold of splits/shrec16_cuts_seed0.txt\n"
            "format: <shape 1> <shape 2>")
    files = []
    for s in ("train", "test"):
        files.append(write_pair_list(out / f"cp2p_seed{seed}_{s}.txt", res[s], f"{s} split; {head}"))
    for f in sorted({v for v in split.values()}):
        sub = [ab for ab in res["test"] if res["folds"][ab] == f]
        files.append(write_pair_list(out / f"cp2p_seed{seed}_test_fold{f}.txt", sub,
                                     f"test pairs with both shapes in fold {f} (fair for the fold-{f} checkpoint)\n"
                                     + head))
    return files


# ----------------------------------------------------------------------------- anchors


#: partial-to-partial spreading (:func:`spread_p2p_anchors`): 32 landmarks, two rounds
#: (docs/p2p.md, tables F and H), residual ≤ 0.04 since stop 27 (table J; 0.08 before);
#: partial-to-full spreads with 64 in three rounds since stop 27
#: (:class:`~partialmatch.anchors.SpreadConfig`), not retuned here; its signature search
#: stays in float64 (partial-to-full's is float32 since stop 30, a rule on those pairs only)
P2P_SPREAD = SpreadConfig(landmarks=32, max_residual=0.04, rounds=2, precision="float64")

#: the gate of the partial-to-partial re-posing (:class:`P2PMatcher`'s ``repose_gate``;
#: ``None``: none, the re-posed anchors are always kept). None: in stop 31 every gate tried
#: lost 0.003–0.005 on the rule's training pairs (docs/p2p.md, table K)
P2P_REPOSE_GATE: "RePoseGate | None" = None

#: which shape the partial-to-partial re-posing moves (:class:`P2PMatcher`'s ``repose_move``):
#: ``"2"`` shape 2 along its placement on shape 1, ``"1"`` the reverse, ``"covered"`` the
#: shape whose first placement covers the larger fraction of its area, ``"both"`` each
#: shape in its own rounds, the anchors of both (:func:`union_anchors`; no gate). Shape 2: in
#: stop 31 moving shape 1 scored 0.010 lower on the rules' training pairs, "covered" 0.002 and
#: "both" 0.011 (docs/p2p.md, table K)
P2P_REPOSE_MOVE = "2"
REPOSE_MOVES = ("2", "1", "covered", "both")

#: the partial-to-partial re-posing (:class:`P2PMatcher`'s ``repose``; ``None``: one pass):
#: two rounds on 10 eigenvectors. Chosen in stop 31 by a rule written before its rows
#: (``benchmarks/p2p_anchor_rule.py``, the third rule; docs/p2p.md, table K) on the CUTS fold
#: models' CP2P-style training pairs: mean IoU over the three folds 0.726 → 0.744 (one round
#: 0.741, outside the 0.002 the rule allows the cheaper variant).
P2P_REPOSE: RePose | None = RePose(k=10, rounds=2)


@dataclass(frozen=True)
class RePoseGate:
    """When to undo the re-posing of shape 2 (:class:`P2PMatcher`'s ``repose_gate``): the
    last re-posed anchors are kept only if they score at least as well as the first
    pass's, and otherwise the first pass's anchors are used (the result says so).

    Attributes:
        score: ``"distortion"``, how far shape 2's placement on shape 1 (``map2``) is from
            an isometry (:func:`~partialmatch.anchors.map_distortion`; kept when at most
            ``margin`` × the first pass's), or ``"anchors"``, the anchors of both shapes
            (kept when at least ``margin`` × the first pass's count).
        margin: the factor.
    """

    score: Literal["distortion", "anchors"] = "distortion"
    margin: float = 1.0

    def __post_init__(self):
        if self.score not in ("distortion", "anchors"):
            raise ValueError(f"unknown RePoseGate.score {self.score!r} (use 'distortion' or 'anchors')")
        if not self.margin > 0:
            raise ValueError(f"RePoseGate.margin must be positive, not {self.margin}")

    def keeps(self, shape1: Mesh, shape2: Mesh, first: "P2PAnchors", last: "P2PAnchors",
              distances: Distances | None = None, which: int = 2) -> tuple[bool, str]:
        """Whether ``last`` (the re-posed anchors, shape ``which`` moved) is kept over
        ``first``, and a note."""
        if self.score == "distortion":
            onto, moved = (shape1, shape2) if which == 2 else (shape2, shape1)
            dist = distances if distances is None or which == 2 else (distances[1], distances[0])
            d0, d1 = (map_distortion(onto, moved, a.placement(which), distances=dist) for a in (first, last))
            return (not np.isfinite(d0)) or d1 <= self.margin * d0, f"map distortion {d1:.3f} against {d0:.3f}"
        n0, n1 = (int(a.mask1.sum() + a.mask2.sum()) for a in (first, last))      # "anchors"
        return n1 >= self.margin * n0, f"{n1} anchors against {n0}"


@dataclass(frozen=True)
class P2PAnchorConfig:
    """The anchor rule on ``P = F1 F2ᵀ`` (see the module docstring).

    Attributes:
        threshold: minimum cosine similarity of a mutual pair (``None``: no threshold).
            Chosen on CP2P-style training pairs (docs/p2p.md).
        centre: subtract the mean feature of the two shapes (all vertices of both)
            before normalising. Without it the cosine of trained DiffusionNet features
            is about 0.97 for RANDOM vertex pairs and about 1.0 for every mutual pair,
            so a threshold selects nothing; centred, random pairs are near 0 and a
            threshold means something, but the mutual pairs (hence the IoU) got worse
            with the shipped models (docs/p2p.md), so it is off by default.
        min_anchors: fewest anchors per shape before the threshold is dropped.
        chunk_bytes: memory bound of one chunk of ``P``.
        consistency: a geometric-consistency filter of the mutual pairs
            (:func:`partialmatch.anchors.consistent_subset`, shape 1 in the role of the
            full shape; ``None``: keep every pair). Alone, every setting tried lowered
            the IoU on CP2P-style training pairs (it raises the anchors' precision but
            thins them; docs/p2p.md, table E); before spreading, σ 0.1 / slack 1 raised
            it (table F; ``python -m partialmatch.p2p tune --filters --spreads``), and
            with the CUTS fold models σ 0.02 / slack 1 (table J, stop 27).
        spread: spread the anchors of each shape by geodesic multilateration from the
            mutual pairs (:func:`spread_p2p_anchors`; ``None``: the pairs' own ends only).
            ``max_residual`` must be set: it is what keeps a vertex outside the overlap
            (whose distances to the landmarks no vertex of the other shape shares) from
            being sent somewhere. 0.08 chosen in table F, two rounds in table H (mean
            IoU 0.661 → 0.666 on 71 training pairs), both with the fine-tuned
            ``cp2p-fold*`` models; retuned with the CUTS fold models, the defaults of
            ``bench cp2p`` since stop 25, by a rule written first
            (``benchmarks/p2p_anchor_rule.py``, two rules): σ 0.05 / slack 1 and
            residual ≤ 0.06 (mean IoU over the three folds' 71 training pairs 0.691 →
            0.718), then σ 0.02 and residual ≤ 0.04 (0.718 → 0.726; table J).
    """

    threshold: float | None = None  # no threshold beat none on training pairs (docs/p2p.md, table C)
    centre: bool = False            # centring lowered the IoU with the shipped models (docs/p2p.md, table C)
    min_anchors: int = 10
    chunk_bytes: int = 256 * 2 ** 20
    # alone, every filter lowered the IoU on training pairs (table E); with spreading σ 0.1 / slack 1 was best with
    # the fine-tuned models (table F), σ 0.02 / slack 1 with the CUTS fold models (table J)
    consistency: ConsistencyConfig | None = ConsistencyConfig(sigma=0.02, slack=1.0)
    spread: SpreadConfig | None = P2P_SPREAD   # docs/p2p.md, tables F and H

    def every_mutual_pair(self) -> "P2PAnchorConfig":
        """This rule with every mutual pair's ends as the anchors, neither filtered nor
        spread (the default before both; the bench's ``fields-all``)."""
        return replace(self, consistency=None, spread=None)


@dataclass(frozen=True)
class P2PAnchors:
    """Anchors on both shapes: ``mask1`` ``(n1,)``, ``mask2`` ``(n2,)`` bool; ``pairs``
    ``(k, 2)`` the mutual pairs kept; ``similarity`` ``(k,)`` theirs; ``notes``;
    ``map2`` ``(n2,)`` int64, each vertex of shape 2 placed on shape 1 (−1: not placed):
    the spreading's placement where it placed one, else the pair's partner (what
    re-posing moves shape 2 along: :class:`P2PMatcher`'s ``repose``); ``map1`` ``(n1,)``
    the same for shape 1 on shape 2."""

    mask1: np.ndarray
    mask2: np.ndarray
    pairs: np.ndarray
    similarity: np.ndarray
    notes: tuple[str, ...] = ()
    map2: np.ndarray | None = None
    map1: np.ndarray | None = None

    def placement(self, which: int) -> np.ndarray:
        """``map1`` (``which`` 1) or ``map2`` (2)."""
        return self.map1 if which == 1 else self.map2


def centre_features(F1: np.ndarray, F2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both shapes' features ``(n1, d)``, ``(n2, d)`` minus their common mean feature
    (over all vertices of both): ``P2PAnchorConfig.centre``."""
    mu = np.concatenate([F1, F2]).mean(axis=0, keepdims=True)
    return F1 - mu, F2 - mu


def mutual_neighbours(st: dict) -> np.ndarray:
    """The mutual nearest-neighbour pairs ``(k, 2)`` (shape-1 vertex, shape-2 vertex) of
    :func:`partialmatch.anchors.similarity_stats` run with shape 1 as its "full" and
    shape 2 as its "part" argument, in shape-2 vertex order."""
    j = np.arange(len(st["nn_full"]))                  # vertices of shape 2
    i = st["nn_full"]                                  # their nearest on shape 1
    mutual = st["nn_part"][i] == j
    return np.stack([i[mutual], j[mutual]], axis=1)


def p2p_anchors(F1, F2, config: P2PAnchorConfig = P2PAnchorConfig()) -> P2PAnchors:
    """Mutual nearest neighbours in cosine similarity, both ends marked.

    Args: ``F1`` ``(n1, d)``, ``F2`` ``(n2, d)`` per-vertex features (any scale).
    """
    F1, F2 = np.asarray(F1, dtype=np.float32), np.asarray(F2, dtype=np.float32)
    if config.centre and F1.ndim == F2.ndim == 2 and F1.shape[1] == F2.shape[1]:  # else similarity_stats says why
        F1, F2 = centre_features(F1, F2)
    st = similarity_stats(F1, F2, normalize=True, chunk_bytes=config.chunk_bytes, with_mass=False)
    # similarity_stats names: "full" = shape 1, "part" = shape 2
    pairs = mutual_neighbours(st)
    sim = st["nn_full_sim"][pairs[:, 1]].astype(np.float64)
    notes: list[str] = []
    keep = np.ones(len(pairs), dtype=bool) if config.threshold is None else sim >= config.threshold
    n1, n2 = len(st["nn_part"]), len(st["nn_full"])
    want = min(config.min_anchors, n1, n2)
    if keep.sum() < want:
        if config.threshold is not None:  # (without one every mutual pair is kept: the note below says it)
            notes.append(f"only {int(keep.sum())} mutual pairs with similarity >= {config.threshold}; "
                         f"kept the {min(want, len(pairs))} most similar mutual pairs")
        keep = np.zeros(len(pairs), dtype=bool)
        keep[np.argsort(-sim, kind="stable")[:want]] = True
    pairs, sim = pairs[keep], sim[keep]
    if len(pairs) < want:
        # fewer mutual pairs than wanted: add the most similar one-sided nearest neighbours of shape 2
        order = np.argsort(-st["nn_full_sim"], kind="stable")[:want]
        extra = np.stack([st["nn_full"][order], order], axis=1)
        notes.append(f"only {len(pairs)} mutual nearest neighbours; added the {want} most similar "
                     "one-sided nearest neighbours")
        pairs = np.concatenate([pairs, extra])
        sim = np.concatenate([sim, st["nn_full_sim"][order].astype(np.float64)])
    return _anchors_of_pairs(pairs.astype(np.int64), sim, n1, n2, tuple(notes))


def _anchors_of_pairs(pairs: np.ndarray, sim: np.ndarray, n1: int, n2: int, notes: tuple[str, ...]) -> P2PAnchors:
    m1 = np.zeros(n1, dtype=bool)
    m2 = np.zeros(n2, dtype=bool)
    m1[pairs[:, 0]] = True
    m2[pairs[:, 1]] = True
    map2, map1 = np.full(n2, -1, dtype=np.int64), np.full(n1, -1, dtype=np.int64)
    map2[pairs[:, 1]] = pairs[:, 0]
    map1[pairs[:, 0]] = pairs[:, 1]
    return P2PAnchors(m1, m2, pairs, sim, notes, map2, map1)


def consistent_p2p_anchors(shape1: Mesh, shape2: Mesh, anchors: P2PAnchors,
                           config: ConsistencyConfig, distances: Distances | None = None) -> P2PAnchors:
    """``anchors`` less the mutual pairs that disagree with the dominant near-isometric
    set of pairs (:func:`partialmatch.anchors.consistent_subset`; the pair normalised
    by :func:`normalize_two`). ``distances``: the pair's
    :func:`~partialmatch.anchors.pair_distances` ``(shape1, shape2)``, to share rows."""
    keep, note = consistent_subset(shape1, shape2, anchors.pairs[:, 0], anchors.pairs[:, 1], config, distances)
    return _anchors_of_pairs(anchors.pairs[keep], anchors.similarity[keep], len(anchors.mask1),
                             len(anchors.mask2), anchors.notes + ((note,) if note else ()))


def spread_p2p_anchors(shape1: Mesh, shape2: Mesh, anchors: P2PAnchors, config: SpreadConfig,
                       distances: Distances | None = None) -> P2PAnchors:
    """``anchors`` with each shape's mask grown by the image of the other shape under
    :func:`partialmatch.anchors.spread_image` from the mutual pairs (shape 1 in the role
    of the full shape for ``mask1``, shape 2 for ``mask2``), which keeps only the
    vertices whose residual is at most ``config.max_residual``; ``notes`` says when a
    shape could not be spread; ``map2`` takes shape 2's placement on shape 1 where it
    has one, ``map1`` shape 1's on shape 2. ``distances``: as in :func:`consistent_p2p_anchors`."""
    if config.max_residual is None:
        raise ValueError("partial-to-partial spreading needs SpreadConfig.max_residual")
    masks, notes, maps = [], list(anchors.notes), [anchors.map2, anchors.map1]
    P = anchors.pairs
    d1, d2 = distances or pair_distances(shape1, shape2)
    roles = ((shape1, shape2, P[:, 0], P[:, 1], anchors.mask1, (d1, d2)),
             (shape2, shape1, P[:, 1], P[:, 0], anchors.mask2, (d2, d1)))
    for k, (onto, src, a, b, mask, dist) in enumerate(roles):
        placed, image = spread_image(onto, src, a, b, config, dist)
        if not image.any():
            notes.append(f"the anchors of shape {k + 1} were not spread ({len(P)} pairs)")
        else:                                    # k = 0: shape 2's vertices placed on shape 1; 1: the reverse
            maps[k] = np.where(placed >= 0, placed, maps[k]) if maps[k] is not None else placed
        masks.append(mask | image)
    return P2PAnchors(masks[0], masks[1], P, anchors.similarity, tuple(notes), maps[0], maps[1])


# ----------------------------------------------------------------------------- the matcher


@dataclass(frozen=True)
class P2PRegionConfig:
    """How the two fitted fields become the two regions.

    Attributes:
        rule: ``"field"`` — the fields' own rule (:class:`partialmatch.fields.TwoFields`,
            ``PairConfig.field.threshold``); ``"relative"`` — on each shape
            ``{f ≥ rho · median of f over that shape's anchors}``: a level set relative
            to what the field reaches on its anchors, so it does not depend on how
            densely the anchors cover the overlap (the paper's BCE fits ``f`` close to
            the local anchor density, ~0.1 for sparse anchors and ~1 for dense ones,
            while ``h`` has a fixed step; measured in docs/p2p.md).
        rho: the fraction for ``"relative"``.
        equal_area: the overlap has the same area on both shapes (the pair is near-isometric),
            which the two level sets need not have. ``"min"``: both regions become the
            largest-``f`` vertices of their shape up to the smaller region's area;
            ``"mean"``: up to the mean of the two areas; ``None``: the regions as the rule
            gives them. Not in the paper (its ``λ1`` term equalises the fields' soft
            areas, not the regions'); judged on training pairs (docs/p2p.md, table I).
    """

    rule: Literal["field", "relative"] = "relative"   # docs/p2p.md: the field rule gave IoU 0.03 (oracle)
    rho: float = 0.02   # docs/p2p.md: best mean IoU over the 3 fine-tuned fold models, each on its own training pairs
    #: docs/p2p.md, table I: on the CUTS fold models' training pairs 0.682 → 0.691 (None: 0.682, "mean": 0.679)
    equal_area: Literal["min", "mean"] | None = "min"


def relative_regions(probabilities: tuple[np.ndarray, np.ndarray], anchors: tuple[np.ndarray, np.ndarray],
                     rho: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """``(region1 (n1,), region2 (n2,))``: ``f_k ≥ rho · median(f_k[anchors_k])`` per shape
    (the anchors are always inside)."""
    out = []
    for f, m in zip(probabilities, anchors):
        f, m = np.asarray(f, dtype=np.float64), np.asarray(m, dtype=bool)
        level = rho * float(np.median(f[m])) if m.any() else 0.5
        out.append((f >= level) | m)
    return out[0], out[1]


def region_from_fields(tf: TwoFields, anchors: tuple[np.ndarray, np.ndarray],
                       config: P2PRegionConfig) -> tuple[np.ndarray, np.ndarray]:
    """The two regions of fitted :class:`TwoFields` under ``config``."""
    if config.rule == "field":
        regions = tf.regions_[0].copy(), tf.regions_[1].copy()
    elif config.rule == "relative":
        regions = relative_regions(tf.probabilities_, anchors, config.rho)
    else:
        raise ValueError(f"unknown region rule {config.rule!r} (use 'field' or 'relative')")
    if config.equal_area is None:
        return regions
    return equal_area_regions(tf.probabilities_, tf.areas_, regions, config.equal_area)


def equal_area_regions(probabilities: tuple[np.ndarray, np.ndarray], areas: tuple[np.ndarray, np.ndarray],
                       regions: tuple[np.ndarray, np.ndarray], how: str = "min") -> tuple[np.ndarray, np.ndarray]:
    """``(region1 (n1,), region2 (n2,))`` of one area: on each shape its largest-``f``
    vertices (:func:`partialmatch.fields.area_threshold`) up to the smaller (``"min"``)
    or the mean (``"mean"``) of the two ``regions``' areas (``areas``: per-vertex, in one
    unit for both shapes)."""
    a = [float(np.asarray(A, dtype=np.float64)[np.asarray(r, dtype=bool)].sum()) for A, r in zip(areas, regions)]
    if how == "min":
        target = min(a)
    elif how == "mean":
        target = 0.5 * (a[0] + a[1])
    else:
        raise ValueError(f"unknown equal_area {how!r} (use 'min', 'mean' or None)")
    out = tuple(area_threshold(f, A, target)[0] for f, A in zip(probabilities, areas))
    return out[0], out[1]



@dataclass
class P2PResult:
    """What :meth:`P2PMatcher.match` returns (arrays on the meshes as passed, after cleaning).

    Attributes:
        regions: ``(region1 (n1,), region2 (n2,))`` bool, the predicted overlap on each shape.
        probabilities: the two fields' values in [0, 1].
        anchors: the two anchor masks the fields were fitted to.
        seconds: seconds per stage (operators, features, anchors, field, total).
        notes: fallbacks worth telling the user.
        view_rotation: ``(3, 3)`` the rotation the PNG shows both shapes turned by (the
            network's input rotation: upright), or ``None``: as given.
    """

    regions: tuple[np.ndarray, np.ndarray]
    probabilities: tuple[np.ndarray, np.ndarray]
    anchors: tuple[np.ndarray, np.ndarray]
    seconds: dict[str, float]
    notes: list[str] = field(default_factory=list)
    shapes: tuple[Mesh, Mesh] | None = None
    view_rotation: np.ndarray | None = None

    def save(self, out_dir: str | os.PathLike, png: bool = True) -> dict[str, Path]:
        """Write ``region1.txt``/``region2.txt`` (one 0/1 per file vertex),
        ``probabilities1.npy``/``probabilities2.npy``, ``part1_region.ply``/``part2_region.ply``
        and ``p2p.png``."""
        from partialmatch.io import write_mesh, write_npy, write_text_lines

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        files: dict[str, Path] = {}
        for k, (mesh, reg, prob) in enumerate(zip(self.shapes, self.regions, self.probabilities), 1):
            files[f"region{k}"] = write_text_lines(out / f"region{k}.txt", mesh.to_original(reg.astype(np.uint8), fill=0), "%d")
            files[f"probabilities{k}"] = write_npy(out / f"probabilities{k}.npy",
                                                   mesh.to_original(prob.astype(np.float32), fill=0.0))
            colors = np.where(reg[:, None], [[214, 39, 40, 255]], [[190, 190, 190, 255]]).astype(np.uint8)
            files[f"ply{k}"] = write_mesh(out / f"part{k}_region.ply", mesh, vertex_colors=colors)
        if png:
            from partialmatch.viz import plot_meshes

            s1, s2 = (rotated(s, self.view_rotation) for s in self.shapes)
            # the fields sit near the local anchor density (often ~0.1), so each is shown / its maximum
            f1, f2 = (p / max(float(np.max(p)), 1e-12) for p in self.probabilities)
            files["png"] = plot_meshes(
                [(s1, f1, "field on shape 1 (/ max)"), (s1, self.regions[0].astype(float), "overlap 1"),
                 (s2, f2, "field on shape 2 (/ max)"), (s2, self.regions[1].astype(float), "overlap 2")],
                out / "p2p.png", cmap="coolwarm")
        return files


@dataclass
class P2PPrepared:
    """A pair after operators and features (meshes as scaled for the extractor). The
    anchors of each rule are computed once per pair (:meth:`anchors`) and shared by the
    calls that ask for them (the bench's methods, a tuning run's rules)."""

    shape1: Mesh
    shape2: Mesh
    ops1: Operators
    ops2: Operators
    F1: np.ndarray
    F2: np.ndarray
    seconds: dict[str, float]
    _memo: dict = field(default_factory=dict, repr=False)   # anchors by rule
    #: the pair's graph distances ``(shape1, shape2)`` (new ones when not given), shared
    #: by the filter and the spreading of every rule
    distances: Distances | None = field(default=None, repr=False)
    #: the shapes as given, where ``shape1``/``shape2`` are decimated copies of them
    #: (:meth:`P2PMatcher.coarsened`; ``None``: not decimated), and each given vertex's
    #: nearest vertex on the copy ``(n_given,)``, by which the results are carried back
    given: tuple[Mesh | None, Mesh | None] = (None, None)
    to_given: tuple[np.ndarray | None, np.ndarray | None] = (None, None)
    notes: tuple[str, ...] = ()

    def __post_init__(self):
        if self.distances is None:
            self.distances = pair_distances(self.shape1, self.shape2)

    def anchors(self, rule: "P2PAnchorConfig") -> tuple["P2PAnchors", float]:
        """The anchors under ``rule``: the mutual pairs (:func:`p2p_anchors`), filtered
        (:func:`consistent_p2p_anchors`) and spread (:func:`spread_p2p_anchors`) where the
        rule asks for it, and the seconds computing them took (reported again when they
        are reused). Each stage is kept, so rules that differ only in a later stage
        share the earlier ones."""
        if rule not in self._memo:
            if rule.spread is not None:
                base, seconds = self.anchors(replace(rule, spread=None))
                t = time.perf_counter()
                anc = spread_p2p_anchors(self.shape1, self.shape2, base, rule.spread, self.distances)
            elif rule.consistency is not None:
                base, seconds = self.anchors(replace(rule, consistency=None))
                t = time.perf_counter()
                anc = consistent_p2p_anchors(self.shape1, self.shape2, base, rule.consistency, self.distances)
            else:
                seconds, t = 0.0, time.perf_counter()
                anc = p2p_anchors(self.F1, self.F2, rule)
            self._memo[rule] = (anc, seconds + time.perf_counter() - t)
        return self._memo[rule]

    def reposed(self, rule: "P2PAnchorConfig", repose: RePose, features,
                which: int = 2) -> tuple["P2PPrepared", float]:
        """This pair with shape ``which``'s (2 by default) features extracted again from its
        coordinates moved along the anchors' placement of it under ``rule``
        (``map2``/``map1``) towards the other shape's pose
        (:meth:`~partialmatch.matching.RePose.moved`; the other shape stays), and the
        seconds the move and the features took. Once per rule, re-posing and shape; the
        child shares this pair's operators, the other shape's features and the graph
        distances."""
        key = ("repose", rule, repose.k, repose.strength, which)
        if key not in self._memo:
            anc, _ = self.anchors(rule)
            t = time.perf_counter()
            if which == 2:
                moved = repose.moved(self.shape2, self.shape1, anc.map2, self.ops2)
                F1, F2 = self.F1, np.asarray(features(moved, self.ops2))
            else:
                moved = repose.moved(self.shape1, self.shape2, anc.map1, self.ops1)
                F1, F2 = np.asarray(features(moved, self.ops1)), self.F2
            child = P2PPrepared(self.shape1, self.shape2, self.ops1, self.ops2, F1, F2, {}, distances=self.distances)
            self._memo[key] = (child, time.perf_counter() - t)
        return self._memo[key]


def union_anchors(a: P2PAnchors, b: P2PAnchors) -> P2PAnchors:
    """Both sets of anchors: the masks' union, both sets of pairs, ``a``'s ``map2`` and
    ``b``'s ``map1`` where ``a`` has none."""
    maps = [np.where(x >= 0, x, y) for x, y in ((a.map2, b.map2), (a.map1, b.map1))]
    return P2PAnchors(a.mask1 | b.mask1, a.mask2 | b.mask2, np.concatenate([a.pairs, b.pairs]),
                      np.concatenate([a.similarity, b.similarity]), a.notes + b.notes, maps[0], maps[1])


def placed_fraction(anchors: P2PAnchors, prep: P2PPrepared, which: int) -> float:
    """The fraction of shape ``which``'s area (its operators' vertex masses) that
    ``anchors`` place on the other shape (``map1``/``map2`` ≥ 0)."""
    mass = np.asarray((prep.ops1 if which == 1 else prep.ops2).mass, dtype=np.float64)
    return float(mass[anchors.placement(which) >= 0].sum() / mass.sum())


def normalize_two(shape1: Mesh, shape2: Mesh) -> tuple[Mesh, Mesh, float]:
    """Scale both shapes by one factor so that the LARGER has area 1 (each centred on
    its own area centroid). Returns ``(shape1, shape2, scale)``. A stand-in for the
    unknown full shape's area (the extractors were trained with the full shape at area 1;
    CUTS parts cover roughly 40–90 % of it)."""
    s = 1.0 / np.sqrt(max(total_area(shape1), total_area(shape2)))
    m1, m2 = (m.with_vertices((m.vertices - area_centroid(m)) * s) for m in (shape1, shape2))
    return m1, m2, float(s)


class P2PMatcher:
    """Finds the overlap of two partial shapes (paper sec. 4.4).

    Args:
        features: a feature extractor ``(mesh, ops) -> (n, d)``
            (:class:`partialmatch.matching.NetworkFeatures` or ``WKSFeatures``).
        anchors: the anchor rule's settings.
        pair: the two-field loss and field settings (:class:`PairConfig`).
        region: how the fitted fields become regions (:class:`P2PRegionConfig`).
        repose: test-time re-posing (:class:`~partialmatch.matching.RePose`, the
            partial-to-full mechanism; ``None``: one pass): after the anchors, shape 2's
            input coordinates are moved along their placement on shape 1 (``map2``,
            low-passed; vertices outside the overlap move with their neighbours), its
            features are extracted again and the anchors found afresh; the fields are
            fitted once, to the last anchors. Not for rotation-invariant features.
            Default :data:`P2P_REPOSE`.
        repose_gate: undo the re-posing when its anchors score worse than the first
            pass's (:class:`RePoseGate`; ``None``: always keep it, the default).
        repose_move: which shape is moved: ``"2"`` (the default, :data:`P2P_REPOSE_MOVE`),
            ``"1"``, ``"covered"``, the one whose first placement on the other covers
            the larger fraction of its area, or ``"both"``, each in its own rounds, the
            fields fitted to the anchors of both (no gate).
        max_verts: where the larger shape has more vertices than this, both are matched
            as quadric-decimated copies, decimated by one factor so that the larger has
            this many (and the two keep their relative density, as the partial-to-full
            matcher keeps a decimated full shape's and its part's), and the regions,
            fields and anchors are carried back to their own vertices (each vertex takes
            its nearest decimated vertex's). Default
            :data:`~partialmatch.matching.DEFAULT_MAX_VERTS`, above every CP2P shape;
            ``None``: no limit.
        distance_worker: as :class:`~partialmatch.matching.PartialMatcher`'s: half of
            each pair's graph-distance rows computed in a second process while torch
            may use two threads or more (the same numbers).
    """

    def __init__(self, features, anchors: P2PAnchorConfig | None = None, pair: PairConfig | None = None,
                 k_operators: int | None = None, device: str = "cpu", cache=True,
                 region: P2PRegionConfig | None = None, repose: RePose | None | str = "default",
                 repose_gate: RePoseGate | None | str = "default", repose_move: str = P2P_REPOSE_MOVE,
                 max_verts: int | None = DEFAULT_MAX_VERTS, distance_worker: bool | WorkerSlot = True):
        self._distance_worker = WorkerSlot.of(distance_worker)
        if repose_move not in REPOSE_MOVES:
            raise ValueError(f"unknown repose_move {repose_move!r} (use {', '.join(REPOSE_MOVES)})")
        self.repose_move = repose_move
        self.features = features
        self.repose = P2P_REPOSE if isinstance(repose, str) else repose
        self.repose_gate = P2P_REPOSE_GATE if isinstance(repose_gate, str) else repose_gate
        self.anchor_config = anchors or P2PAnchorConfig()
        self.region_config = region or P2PRegionConfig()
        pc = pair or PairConfig()
        if device != pc.field.device:
            pc = replace(pc, field=pc.field.with_(device=device))
        self.pair_config = pc
        need = [int(getattr(features, "k_operators", 0)), pc.field.k if pc.field.embedding == "lbo" else 0]
        self.k_operators = int(k_operators or max(need))
        self.cache = cache
        if max_verts is not None and not (isinstance(max_verts, (int, np.integer)) and max_verts > 0):
            raise ValueError(f"max_verts must be a positive integer or None, got {max_verts!r}")
        self.max_verts = None if max_verts is None else int(max_verts)

    def coarsened(self, shape1: Mesh, shape2: Mesh
                  ) -> tuple[tuple[Mesh, Mesh], tuple[np.ndarray | None, np.ndarray | None], list[str]]:
        """Both shapes decimated as ``max_verts`` says: the meshes to match, each given
        vertex's nearest vertex on them (``None`` for a shape not decimated) and the note
        saying so. One factor for both, ``max_verts`` over the larger's vertex count;
        neither below 4× ``k_operators`` vertices."""
        n = max(shape1.n_verts, shape2.n_verts)
        if self.max_verts is None or n <= self.max_verts:
            return (shape1, shape2), (None, None), []
        shapes, back, done_notes = [], [], []
        for k, s in enumerate((shape1, shape2), 1):
            done = decimated_nearest(s, round(s.n_verts * self.max_verts / n), min_verts=4 * self.k_operators)
            shapes.append(s if done is None else done[0])
            back.append(None if done is None else done[1])
            if done is not None:
                done_notes.append(f"shape {k} from {s.n_verts} to {done[0].n_verts}")
        notes = [f"matched decimated ({'; '.join(done_notes)} vertices; max_verts {self.max_verts}, both by one "
                 "factor); regions, fields and anchors carried back by nearest vertex"] if done_notes else []
        return (shapes[0], shapes[1]), (back[0], back[1]), notes

    def prepare(self, shape1: Mesh, shape2: Mesh, normalize: bool = True) -> P2PPrepared:
        """Operators and features (``normalize``: :func:`normalize_two` first; then both
        decimated as :meth:`coarsened` says)."""
        sec: dict[str, float] = {}
        if normalize:
            shape1, shape2, _ = normalize_two(shape1, shape2)
        t = time.perf_counter()
        given = (shape1, shape2)
        (shape1, shape2), to_given, notes = self.coarsened(shape1, shape2)
        o1 = get_operators(shape1, k=self.k_operators, cache=self.cache)
        o2 = get_operators(shape2, k=self.k_operators, cache=self.cache)
        sec["operators"] = time.perf_counter() - t
        t = time.perf_counter()
        F1, F2 = self.features(shape1, o1), self.features(shape2, o2)
        sec["features"] = time.perf_counter() - t
        return P2PPrepared(shape1, shape2, o1, o2, np.asarray(F1), np.asarray(F2), sec,
                           distances=pair_distances(shape1, shape2, self._distance_worker),
                           given=tuple(g if b is not None else None for g, b in zip(given, to_given)),
                           to_given=to_given, notes=tuple(notes))

    def fit_fields(self, prep: P2PPrepared, m1: np.ndarray, m2: np.ndarray) -> TwoFields:
        """:class:`TwoFields` on the prepared pair with anchor masks ``m1`` ``(n1,)``, ``m2`` ``(n2,)``."""
        fc = self.pair_config.field
        reuse = fc.embedding == "lbo" and fc.boundary == "neumann" and fc.laplacian_kind == "cotan"
        s1, s2 = (prep.ops1, prep.ops2) if reuse else (prep.shape1, prep.shape2)
        return TwoFields(self.pair_config).fit(s1, m1, s2, m2)

    def anchors(self, prep: P2PPrepared, rule: P2PAnchorConfig | None = None,
                repose: RePose | None | str = "default", gate: RePoseGate | None | str = "default",
                move: str | None = None) -> tuple[P2PAnchors, dict[str, float], list[str]]:
        """The anchors the fields are fitted to: under ``rule`` (default: the matcher's;
        :meth:`P2PPrepared.anchors`) after the re-posing ``repose``, its ``gate`` and
        ``move`` (defaults: the matcher's; ``None``: one pass, no gate), with the seconds
        of the anchor and re-posing stages and the notes saying what the re-posing did."""
        rule = rule or self.anchor_config
        rp = repose_for(self.features, self.repose if isinstance(repose, str) else repose)
        gate = self.repose_gate if isinstance(gate, str) else gate
        move = move or self.repose_move
        first, seconds = prep.anchors(rule)
        sec, notes, which = {"anchors": seconds}, [], 1 if move == "1" else 2
        if move == "covered":
            which = 1 if placed_fraction(first, prep, 1) > placed_fraction(first, prep, 2) else 2
        anc = self._reposed_anchors(prep, rule, rp, which, sec)
        if rp is not None and move == "both":      # and shape 1 moved the other way: the union of both
            other = self._reposed_anchors(prep, rule, rp, 1, sec)
            anc = union_anchors(anc, other)
            notes.append(f"re-posed {rp.rounds}× both ways: each shape's features extracted again with its "
                         f"coordinates moved {rp.strength:g}× along its placement on the other (low-passed on "
                         f"{rp.k} eigenvectors); the anchors of both")
        elif rp is not None:
            notes.append(f"re-posed {rp.rounds}×: shape {which}'s features extracted again with its coordinates "
                         f"moved {rp.strength:g}× along its placement on shape {3 - which} (low-passed on {rp.k} "
                         "eigenvectors)")
            if gate is not None:
                t = time.perf_counter()
                keep, why = gate.keeps(prep.shape1, prep.shape2, first, anc, prep.distances, which)
                sec["repose"] += time.perf_counter() - t
                if not keep:
                    anc = first
                    notes.append(f"re-posing undone: its anchors scored worse than the first pass's ({why})")
        return anc, sec, notes

    def _reposed_anchors(self, prep: P2PPrepared, rule: P2PAnchorConfig, rp: RePose | None, which: int,
                         sec: dict[str, float]) -> P2PAnchors:
        """The anchors under ``rule`` after ``rp.rounds`` re-posed rounds moving shape
        ``which`` (none when ``rp`` is ``None``); the rounds' seconds are added to ``sec``
        (the first pass's the caller counts, once however many chains start from it)."""
        anc = prep.anchors(rule)[0]
        for _ in range(rp.rounds if rp is not None else 0):
            prep, seconds = prep.reposed(rule, rp, self.features, which)
            sec["repose"] = sec.get("repose", 0.0) + seconds
            anc, seconds = prep.anchors(rule)
            sec["anchors"] += seconds
        return anc

    def match_prepared(self, prep: P2PPrepared, anchors: P2PAnchorConfig | None = None,
                       use_field: bool = True, repose: RePose | None | str = "default",
                       gate: RePoseGate | None | str = "default", move: str | None = None) -> P2PResult:
        """Anchors, re-posed as ``repose`` and ``gate`` say (defaults the matcher's;
        ``None``: one pass, no gate; :meth:`anchors`), and the two fields
        (``use_field=False``: the anchors are the regions)."""
        anc, stages, notes = self.anchors(prep, anchors, repose, gate, move)
        sec = {**prep.seconds, **stages}
        t = time.perf_counter()
        if use_field:
            tf = self.fit_fields(prep, anc.mask1, anc.mask2)
            regions, probs = region_from_fields(tf, (anc.mask1, anc.mask2), self.region_config), tf.probabilities_
        else:
            regions = (anc.mask1.copy(), anc.mask2.copy())
            probs = (anc.mask1.astype(float), anc.mask2.astype(float))
        # the masks are the result's own: anc is shared by the pair's other calls
        masks, shapes = [anc.mask1.copy(), anc.mask2.copy()], [prep.shape1, prep.shape2]
        regions, probs = list(regions), list(probs)
        for i, back in enumerate(prep.to_given):      # from a decimated copy back to the shape as given
            if back is not None:
                regions[i], probs[i], masks[i], shapes[i] = regions[i][back], probs[i][back], masks[i][back], \
                    prep.given[i]
        sec["field"] = time.perf_counter() - t
        sec["total"] = sum(sec.values())
        return P2PResult(regions=tuple(regions), probabilities=tuple(probs), anchors=tuple(masks),
                         seconds=sec, notes=list(prep.notes) + list(anc.notes) + notes, shapes=tuple(shapes),
                         view_rotation=getattr(self.features, "input_rotation", None))

    def match(self, shape1: Mesh, shape2: Mesh, normalize: bool = True) -> P2PResult:
        return self.match_prepared(self.prepare(shape1, shape2, normalize))


def _features(kind: str, checkpoint, device: str = "cpu"):
    from partialmatch.matching import NetworkFeatures, WKSFeatures

    if kind == "wks":
        return WKSFeatures()
    if checkpoint is None:
        raise CheckpointError("no checkpoint given: pass --checkpoint (or use --features wks)")
    return NetworkFeatures(checkpoint, device=device)


# ----------------------------------------------------------------------------- benchmark

METHODS = ("anchors", "fields", "fields-all", "oracle", "whole")
MAIN_METHOD = "fields"
ORACLE_FRACTION = 0.1


@dataclass
class CP2PConfig:
    """Benchmark settings. ``methods``: ``anchors`` (the anchors, filtered and spread,
    are the regions), ``fields`` (ours: anchors + two fields), ``fields-all`` (every
    mutual pair's ends, neither filtered nor spread, + two fields: the previous
    default), ``oracle`` (a random ``oracle_fraction``
    of the GT overlap on both shapes as anchors + two fields: isolates the field stage),
    ``whole`` (each whole shape as its region: the trivial baseline, IoU = the GT
    overlap's area fraction; no features)."""

    methods: tuple[str, ...] = METHODS
    anchors: P2PAnchorConfig = P2PAnchorConfig()
    pair: PairConfig = field(default_factory=PairConfig)
    region: P2PRegionConfig = P2PRegionConfig()
    oracle_fraction: float = ORACLE_FRACTION
    seed: int = 0
    device: str = "cpu"
    # without a checkpoint: which fold models (training.FOLD_MODELS): "cuts", the CUTS fold
    # models (test pairs 0.620), or "cp2p", earlier CUTS fold models fine-tuned on
    # partial-to-partial pairs (0.596; docs/p2p.md)
    fold_models: str = "cuts"
    repose: RePose | None = P2P_REPOSE     # the matchers' (P2PMatcher; bench cp2p --repose)
    max_verts: int | None = DEFAULT_MAX_VERTS   # the matchers' (P2PMatcher; bench cp2p --max-verts)


class ShapeStore:
    """SHREC'16 CUTS shapes by name (dataset normalisation: the null shape has area 1),
    with their GT region on the null shape; loaded on first use, one class at a time."""

    def __init__(self, data_dir=None):
        from partialmatch.datasets import list_pairs

        self.data_dir = data_dir
        self.names = set(list_pairs("shrec16-cuts", data_dir))
        self._pairs: dict[str, object] = {}

    def check(self, names: Iterable[str], where: str | os.PathLike | None = None) -> None:
        unknown = sorted(set(names) - self.names)
        if unknown:
            raise DatasetError(f"unknown SHREC'16 CUTS shape name(s): {', '.join(unknown[:5])}", where)

    def load(self, names: Iterable[str]) -> None:
        from partialmatch.datasets import load_pairs

        todo = sorted(set(names) - set(self._pairs))
        for p in load_pairs("shrec16-cuts", self.data_dir, names=todo) if todo else []:
            self._pairs[p.name] = p

    def get(self, name: str):
        if name not in self._pairs:
            self.load([name])
        return self._pairs[name]

    def region(self, name: str) -> np.ndarray:
        return self.get(name).gt_region()

    def forget(self, names: Iterable[str]) -> None:
        """Free the loaded shapes ``names`` (they are loaded again when asked for)."""
        for n in names:
            self._pairs.pop(n, None)

    def keep_only(self, names: set[str]) -> None:
        """Free every loaded shape not in ``names``."""
        self.forget([n for n in self._pairs if n not in names])


def gt_overlap(store: ShapeStore, a: str, b: str) -> tuple[np.ndarray, np.ndarray]:
    pa, pb = store.get(a), store.get(b)
    if pa.cls != pb.cls:
        raise DatasetError(f"{a} and {b} are of different classes ({pa.cls}, {pb.cls}): no common null shape")
    return overlap_masks(pa.full, pa.part, pa.corr, pb.part, pb.corr, regions=(store.region(a), store.region(b)))


def _scores(regions, gts, areas) -> dict:
    s1 = region_scores(regions[0], gts[0], areas[0])
    s2 = region_scores(regions[1], gts[1], areas[1])
    out = {k: 0.5 * (s1[k] + s2[k]) for k in ("precision", "recall", "iou")}
    out["shape1"], out["shape2"] = s1, s2
    return out


def _on_copy(mask: np.ndarray, back: np.ndarray | None, n_copy: int) -> np.ndarray:
    """A given shape's vertex mask ``(n_given,)`` on its decimated copy ``(n_copy,)``: the
    copy's vertices nearest to a masked vertex (``back``: each given vertex's nearest on
    the copy; ``None``: not decimated, the mask itself)."""
    if back is None:
        return mask
    out = np.zeros(n_copy, dtype=bool)
    out[back[mask]] = True
    return out


def run_pair(store: ShapeStore, a: str, b: str, matcher: P2PMatcher, config: CP2PConfig) -> dict:
    """All methods on one pair: ``{name, shape1, shape2, methods: {m: {precision, recall, iou,
    shape1: {...}, shape2: {...}, seconds, anchors}}}``; scores are means over the two shapes."""
    pa, pb = store.get(a), store.get(b)
    o1, o2 = gt_overlap(store, a, b)
    # the data set's normalisation (null shape area 1, both parts in its frame)
    prep = matcher.prepare(pa.part, pb.part, normalize=False)
    # the results are on the shapes as given (carried back from decimated copies, if any)
    areas = tuple(np.asarray(o.mass, float) if g is None else vertex_areas(g.vertices, g.faces)
                  for o, g in zip((prep.ops1, prep.ops2), prep.given))
    row = {"name": f"{a} {b}", "shape1": a, "shape2": b, "n1": pa.part.n_verts, "n2": pb.part.n_verts,
           "gt_fraction": [float(areas[0][o1].sum() / areas[0].sum()), float(areas[1][o2].sum() / areas[1].sum())],
           "methods": {}}
    base = sum(prep.seconds.values())
    for method in config.methods:
        if method == "whole":
            regions = (np.ones(len(o1), dtype=bool), np.ones(len(o2), dtype=bool))
            n_anc, sec, notes = (0, 0), 0.0, []
        elif method == "oracle":
            t = time.perf_counter()
            m1 = random_anchors(o1, config.oracle_fraction, seed=config.seed)
            m2 = random_anchors(o2, config.oracle_fraction, seed=config.seed + 1)
            c1, c2 = (_on_copy(m, back, s.n_verts) for m, back, s in zip((m1, m2), prep.to_given,
                                                                             (prep.shape1, prep.shape2)))
            tf = matcher.fit_fields(prep, c1, c2)
            regions = tuple(r if back is None else r[back] for r, back in
                            zip(region_from_fields(tf, (c1, c2), matcher.region_config), prep.to_given))
            n_anc, sec, notes = (int(m1.sum()), int(m2.sum())), time.perf_counter() - t, []
        else:
            # fields-all: every mutual pair, neither filtered nor spread
            rule = matcher.anchor_config.every_mutual_pair() if method == "fields-all" else None
            res = matcher.match_prepared(prep, anchors=rule, use_field=method != "anchors")
            regions, sec, notes = res.regions, res.seconds["total"], res.notes
            n_anc = (int(res.anchors[0].sum()), int(res.anchors[1].sum()))
            if method == "fields":
                s_anc = _scores(res.anchors, (o1, o2), areas)
                row["anchor_precision"] = [s_anc["shape1"]["precision"], s_anc["shape2"]["precision"]]
        s = _scores(regions, (o1, o2), areas)
        s["seconds"] = float(sec if method != "oracle" else sec + base)
        s["anchors"] = list(n_anc)
        if notes:
            s["notes"] = list(notes)
        row["methods"][method] = s
    return row


def _checkpoint_for(a: str, b: str, checkpoint, split, fold_models: str) -> str | None:
    """The given checkpoint, else the shipped fold checkpoint that held out both shapes'
    fold, of the family ``fold_models`` (:attr:`CP2PConfig.fold_models`, where its default
    is chosen)."""
    if checkpoint:
        return str(checkpoint)
    from partialmatch.bench import fold_checkpoint

    f = _shape_fold(split, a, b)
    if f is None:
        raise CheckpointError(f"pair {a} {b}: the shapes are in different folds, so no fold checkpoint is fair; "
                              "pass --checkpoint to evaluate with one model")
    return fold_checkpoint(f, f"pair {a} {b}", fold_models)


def run_benchmark(pairs_file: str | os.PathLike | None = None, data_dir=None, checkpoint=None,
                  features: str = "network", limit: int | None = None, config: CP2PConfig | None = None,
                  json_out=None, plot=None, resume: bool = True, progress: bool = True,
                  log: Callable[[str], None] = print) -> dict:
    """The CP2P-style benchmark on the pairs of ``pairs_file`` (default: the shipped
    seed-0 test list). Prints a table; writes JSON (top-level ``precision``, ``recall``,
    ``iou``, ``seconds_per_pair`` of the main method ``fields``; ``methods``; per-pair
    ``pairs``) and the cumulative IoU plot. Finished pairs go to
    ``<json_out>.partial.jsonl`` and are skipped on a rerun."""
    from tqdm import tqdm

    from partialmatch.bench import (append_row, drop_stale, finished_rows, plot_iou_curves, run_settings, summarise,
                                    weights_id, write_result)
    from partialmatch.training import default_split_path, read_split

    config = config or CP2PConfig()
    pairs_file = Path(pairs_file) if pairs_file else default_pair_list("test")
    pairs = read_pair_list(pairs_file)
    if limit is not None:
        pairs = pairs[: max(int(limit), 0)]
    store = ShapeStore(data_dir)
    store.check([n for ab in pairs for n in ab], pairs_file)
    split = read_split(default_split_path()) if default_split_path().exists() else None
    settings = run_settings(dataset="cp2p", features=features, checkpoint=checkpoint, config=config)
    partial_path, done = finished_rows(json_out, resume, log, settings)

    def checkpoint_of(a: str, b: str) -> str | None:
        return None if features == "wks" else _checkpoint_for(a, b, checkpoint, split, config.fold_models)

    ids: dict[str, str] = {}
    drop_stale(done, lambda name: checkpoint_of(*name.split()), partial_path, log, ids)
    names = [f"{a} {b}" for a, b in pairs]
    todo = [(a, b) for a, b in pairs if f"{a} {b}" not in done]
    matchers: dict[str, P2PMatcher] = {}
    slot = WorkerSlot()                    # the matchers share one distance worker
    rows = [done[n] for n in names if n in done]
    bar = tqdm(total=len(todo), desc="bench cp2p", disable=not progress, unit="pair")
    for t, (a, b) in enumerate(todo):
        ckpt = checkpoint_of(a, b)
        key = ckpt or "wks"
        if key not in matchers:
            matchers[key] = P2PMatcher(_features(features, ckpt, config.device), anchors=config.anchors,
                                       pair=config.pair, device=config.device, region=config.region,
                                       repose=config.repose, max_verts=config.max_verts, distance_worker=slot)
        row = run_pair(store, a, b, matchers[key], config)
        row["checkpoint"] = Path(ckpt).name if ckpt else "wks"
        row["weights"] = weights_id(ckpt, ids) if ckpt else None
        row["fold"] = _shape_fold(split, a, b)
        rows.append(row)
        append_row(partial_path, row, settings)
        bar.update(1)
        bar.set_postfix(iou=f"{row['methods'].get(MAIN_METHOD, {}).get('iou', float('nan')):.3f}")
        # pairs are grouped by class in the shipped lists: free shapes no later pair needs
        store.keep_only({n for ab in todo[t + 1:] for n in ab})
    bar.close()
    order = {n: i for i, n in enumerate(names)}
    rows.sort(key=lambda r: order.get(r["name"], 0))
    result = {"dataset": "cp2p", "pairs_file": str(pairs_file),
              **summarise(rows, config.methods, MAIN_METHOD, per_shape=("shape1", "shape2")),
              "published": {"paper": PAPER_IOU, "dpfm": DPFM_IOU},
              "anchor_threshold": config.anchors.threshold, "anchor_centre": config.anchors.centre,
              "region_rule": config.region.__dict__, "features": features,
              "checkpoint": None if features == "wks" else str(checkpoint or f"{config.fold_models} fold checkpoints"),
              "settings": settings, "pairs": rows}
    log(format_table(result))
    write_result(json_out, result, log)
    if plot:
        plot_iou_curves(rows, config.methods, plot, "CP2P-style", log)
    return result


#: the columns of :func:`format_table`
TABLE_COLUMNS = [("precision", "precision", 9, 3), ("recall", "recall", 9, 3), ("IoU", "iou", 7, 3),
                 ("IoU 1", "shape1.iou", 7, 3), ("IoU 2", "shape2.iou", 7, 3), ("s/pair", "seconds", 8, 2)]


def format_table(result: dict) -> str:
    from partialmatch.bench import method_table

    return "\n".join([f"cp2p ({result['pairs_file']}): {result['n_pairs']} pairs, area-weighted, mean of both shapes",
                      *method_table(result["methods"], TABLE_COLUMNS, width=10),
                      f"published CP2P test IoU: paper {PAPER_IOU:.3f}, DPFM {DPFM_IOU:.3f}"])


# ----------------------------------------------------------------------------- threshold tuning


def tune_pairs(pairs_file: str | os.PathLike, folds: Iterable[int] | None = None, stride: int = 1,
               limit: int | None = None) -> list[tuple[str, str]]:
    """The pairs of ``pairs_file`` whose two shapes both lie in ``folds`` of the CUTS
    split (all pairs when ``None``), then every ``stride``-th, at most ``limit``."""
    pairs = read_pair_list(pairs_file)
    if folds is not None:
        from partialmatch.training import default_split_path, read_split

        split = read_split(default_split_path())
        keep = {int(f) for f in folds}
        pairs = [(a, b) for a, b in pairs if split.get(a) in keep and split.get(b) in keep]
    return pairs[:: max(int(stride), 1)][:limit]


def tune_threshold(pairs_file: str | os.PathLike, thresholds: Iterable[float | None], data_dir=None,
                   checkpoint=None, features: str = "network", limit: int | None = None,
                   config: CP2PConfig | None = None, progress: bool = True, stride: int = 1,
                   folds: Iterable[int] | None = None,
                   filters: Iterable[ConsistencyConfig | None] = (None,),
                   spreads: Iterable[SpreadConfig | None] = (None,),
                   reposes: Iterable[RePose | None] = (None,),
                   gates: Iterable[RePoseGate | None] = (None,), moves: Iterable[str] = (P2P_REPOSE_MOVE,)) -> dict:
    """Mean IoU (anchors + two fields) of each anchor rule — every ``threshold`` with
    every consistency filter of ``filters`` (``None``: no filter), every spreading of
    ``spreads`` (``None``: none), every re-posing of ``reposes`` (``None``: one
    pass), every gate of ``gates`` (``None``: none) and every ``moves`` — on the pairs of
    :func:`tune_pairs` (meant for the TRAINING list, with ``folds`` = the checkpoint's
    training folds); features are computed once per pair.
    Returns ``{"thresholds": [...], "filters": [...], "spreads": [...], "reposes": [...],
    "gates": [...], "moves": [...], "iou": [...], "anchor_precision":
    [...], "anchors": [...] (mean count per shape), "per_pair": [...], "best": i}``, the
    lists aligned (one entry per rule), ``best`` the index of the highest mean IoU."""
    from tqdm import tqdm

    config = config or CP2PConfig()
    pairs = tune_pairs(pairs_file, folds, stride, limit)
    reposes, gates = list(reposes), list(gates)
    rules = [(replace(config.anchors, threshold=t, consistency=f, spread=sp), rp, g, mv)
             for mv in moves for g in gates for rp in reposes for sp in spreads for f in filters for t in thresholds]
    store = ShapeStore(data_dir)
    store.check([n for ab in pairs for n in ab], pairs_file)
    matcher = P2PMatcher(_features(features, checkpoint, config.device), pair=config.pair, device=config.device,
                         region=config.region)
    ious = np.zeros((len(pairs), len(rules)))
    precs = np.zeros_like(ious)
    counts = np.zeros_like(ious)
    per_pair = []
    for r, (a, b) in enumerate(tqdm(pairs, desc="tune anchors", disable=not progress, unit="pair")):
        o = gt_overlap(store, a, b)
        pa, pb = store.get(a), store.get(b)
        prep = matcher.prepare(pa.part, pb.part, normalize=False)
        areas = (np.asarray(prep.ops1.mass, float), np.asarray(prep.ops2.mass, float))
        for c, (rule, rp, g, mv) in enumerate(rules):
            res = matcher.match_prepared(prep, anchors=rule, repose=rp, gate=g, move=mv)
            ious[r, c] = _scores(res.regions, o, areas)["iou"]
            precs[r, c] = _scores(res.anchors, o, areas)["precision"]
            counts[r, c] = 0.5 * (res.anchors[0].sum() + res.anchors[1].sum())
        per_pair.append({"name": f"{a} {b}", "iou": ious[r].tolist(), "anchor_precision": precs[r].tolist()})
        store.forget((a, b))
    mean = ious.mean(axis=0) if len(pairs) else np.full(len(rules), np.nan)
    return {"pairs_file": str(pairs_file), "folds": None if folds is None else sorted(int(f) for f in folds),
            "stride": stride, "limit": limit, "n_pairs": len(pairs), "features": features,
            "checkpoint": str(checkpoint) if checkpoint else None, "centre": config.anchors.centre,
            "region_rule": config.region.__dict__, "field": config.pair.field.__dict__,
            "thresholds": [rule.threshold for rule, *_ in rules],
            "filters": [None if rule.consistency is None else rule.consistency.__dict__ for rule, *_ in rules],
            "spreads": [None if rule.spread is None else rule.spread.__dict__ for rule, *_ in rules],
            "reposes": [None if rp is None else {"k": rp.k, "strength": rp.strength, "rounds": rp.rounds}
                        for _, rp, *_ in rules],
            "gates": [None if g is None else g.__dict__ for _, _, g, _ in rules],
            "moves": [mv for *_, mv in rules],
            "iou": mean.tolist(), "anchor_precision": precs.mean(axis=0).tolist(),
            "anchors": counts.mean(axis=0).tolist(), "per_pair": per_pair,
            "best": int(np.argmax(mean)) if len(pairs) else None}


def parse_filter(text: str) -> ConsistencyConfig | None:
    """``"none"`` → ``None``; ``"SIGMA/SLACK"`` (e.g. ``"0.05/1"``) → that
    :class:`~partialmatch.anchors.ConsistencyConfig`."""
    if text.strip().lower() == "none":
        return None
    try:
        sigma, slack = (float(x) for x in text.split("/"))
    except ValueError:
        raise PartialMatchError(f"bad filter {text!r}: use 'none' or SIGMA/SLACK, e.g. 0.05/1") from None
    return ConsistencyConfig(sigma=sigma, slack=slack)


def parse_spread(text: str) -> SpreadConfig | None:
    """``"none"`` → ``None``; ``"RESIDUAL"`` (e.g. ``"0.08"``) → a
    :class:`~partialmatch.anchors.SpreadConfig` with that ``max_residual`` and one round;
    ``"RESIDUALxROUNDS"`` (e.g. ``"0.08x2"``) → that many rounds."""
    if text.strip().lower() == "none":
        return None
    residual, x, rounds = text.strip().lower().partition("x")
    try:
        config = replace(P2P_SPREAD, max_residual=float(residual), rounds=int(rounds) if x else 1)
    except ValueError:
        raise PartialMatchError(f"bad spreading {text!r}: use 'none', a residual, e.g. 0.08, "
                                "or a residual and rounds, e.g. 0.08x2") from None
    if config.rounds < 1:
        raise PartialMatchError(f"bad spreading {text!r}: at least one round")
    return config


def parse_gate(text: str) -> RePoseGate | None:
    """``"none"`` → ``None``; ``"distortion"`` / ``"anchors"``, optionally ``:MARGIN``
    (e.g. ``"distortion:1.5"``) → that :class:`RePoseGate`."""
    if text.strip().lower() == "none":
        return None
    score, _, margin = text.strip().lower().partition(":")
    try:
        return RePoseGate(score, float(margin) if margin else 1.0)
    except ValueError:            # a margin that is no number, or RePoseGate's own checks
        raise PartialMatchError(f"bad re-posing gate {text!r}: use none, distortion[:MARGIN] or anchors[:MARGIN]") from None


def parse_repose(text: str | None) -> RePose | None:
    """``"off"`` → ``None``; ``"K"`` / ``"KxR"`` → a :class:`~partialmatch.matching.RePose`
    on ``K`` eigenvectors in ``R`` rounds (one when not given); ``None`` →
    :data:`P2P_REPOSE`."""
    try:
        return repose_option(text, P2P_REPOSE)
    except ValueError as e:
        raise PartialMatchError(f"bad re-posing {text!r}: {e}") from None


# ----------------------------------------------------------------------------- script


def main(argv: list[str] | None = None) -> int:
    """``python -m partialmatch.p2p make-pairs|tune ...``."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m partialmatch.p2p")
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("make-pairs", help="write the CP2P-style pair lists")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--n-pairs", type=int, default=DEFAULT_N_PAIRS)
    s.add_argument("--out", default=str(SPLITS_DIR))
    s.add_argument("--data-dir", default=None)
    s = sub.add_parser("tune", help="mean IoU per anchor rule (threshold, filter) on a (training) pair list")
    s.add_argument("--pairs", default=str(default_pair_list("train")))
    s.add_argument("--thresholds", default="none,0.9,0.95,0.98")
    s.add_argument("--checkpoint", default=None)
    s.add_argument("--features", default="network", choices=["network", "wks"])
    s.add_argument("--limit", type=int, default=None)
    s.add_argument("--stride", type=int, default=1, help="every N-th pair of the list")
    s.add_argument("--folds", default=None,
                   help="keep pairs with both shapes in these CUTS folds (the checkpoint's training folds), e.g. 1,2")
    s.add_argument("--centre", action="store_true", help="centre the features (both shapes' mean) before the cosine")
    s.add_argument("--filters", default="none",
                   help="consistency filters of the mutual pairs, comma-separated: none or SIGMA/SLACK "
                        "(e.g. none,0.05/1); every threshold is tried with every filter")
    s.add_argument("--spreads", default="none",
                   help="spreading of the anchors, comma-separated: none, the largest residual kept (one round; "
                        "e.g. 0.08) or RESIDUALxROUNDS (e.g. 0.08x2); every combination with the filters and "
                        "thresholds is tried")
    s.add_argument("--reposes", default="off",
                   help="re-posing of shape 2, comma-separated: off, K (one round on K eigenvectors) or KxR "
                        "(R rounds), e.g. off,10; every combination with the rules above is tried")
    s.add_argument("--repose-gates", default="none",
                   help="gates of the re-posing, comma-separated: none, distortion[:MARGIN] or anchors[:MARGIN] "
                        "(RePoseGate); every combination with the rules above is tried")
    s.add_argument("--repose-moves", default=P2P_REPOSE_MOVE,
                   help=f"which shape the re-posing moves, comma-separated: {', '.join(REPOSE_MOVES)} "
                        "(P2PMatcher's repose_move); every combination with the rules above is tried")
    s.add_argument("--data-dir", default=None)
    s.add_argument("--json", default=None)
    a = p.parse_args(argv)
    try:
        if a.cmd == "make-pairs":
            for f in write_default_lists(a.out, a.data_dir, seed=a.seed, n_pairs=a.n_pairs):
                print(f"wrote {f} ({len(read_pair_list(f))} pairs)")
        else:
            ts = [None if t.strip().lower() == "none" else float(t) for t in a.thresholds.split(",")]
            folds = [int(f) for f in a.folds.split(",")] if a.folds else None
            filters = [parse_filter(f) for f in a.filters.split(",")]
            spreads = [parse_spread(x) for x in a.spreads.split(",")]
            reposes = [parse_repose(x) for x in a.reposes.split(",")]
            gates = [parse_gate(x) for x in a.repose_gates.split(",")]
            moves = [m.strip() for m in a.repose_moves.split(",")]
            if any(m not in REPOSE_MOVES for m in moves):
                raise PartialMatchError(f"--repose-moves: use {', '.join(REPOSE_MOVES)}, not {a.repose_moves!r}")
            cfg = CP2PConfig(anchors=P2PAnchorConfig(centre=a.centre))
            res = tune_threshold(a.pairs, ts, a.data_dir, a.checkpoint, a.features, a.limit, config=cfg,
                                 stride=a.stride, folds=folds, filters=filters, spreads=spreads, reposes=reposes,
                                 gates=gates, moves=moves)
            labels = [f"threshold {t}, filter " + ("none" if f is None else f"{f['sigma']:g}/{f['slack']:g}")
                      + ", spread " + ("none" if sp is None else f"{sp['max_residual']:g}"
                                       + (f"x{sp['rounds']}" if sp["rounds"] > 1 else ""))
                      + ("" if rp is None else f", repose {rp['k']}x{rp['rounds']}")
                      + ("" if g is None else f", gate {g['score']}:{g['margin']:g}")
                      + ("" if mv == P2P_REPOSE_MOVE else f", moving {mv}")
                      for t, f, sp, rp, g, mv in zip(res["thresholds"], res["filters"], res["spreads"], res["reposes"],
                                                     res["gates"], res["moves"])]
            for lab, i, pr, n in zip(labels, res["iou"], res["anchor_precision"], res["anchors"]):
                print(f"{lab}: IoU {i:.3f}, anchor precision {pr:.3f}, anchors per shape {n:.0f}")
            if res["best"] is not None:
                print(f"best: {labels[res['best']]} ({res['n_pairs']} pairs of {res['pairs_file']})")
            if a.json:
                with atomic_path(a.json) as tmp:
                    Path(tmp).write_text(json.dumps(res, indent=1))
    except PartialMatchError as e:
        print(f"error: {e}")
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
