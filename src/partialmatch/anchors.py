"""Sparse, confident anchors on the full shape from feature similarity (paper sec. 4.2).

The paper's rule: ``P = softmax(F_f F_pᵀ)`` with the softmax over the full shape's
vertices (one distribution per partial vertex), and vertex ``i`` of the full shape
is an anchor when ``(P 1)_i ≥ c`` (``c = 0.02``, paper sec. 4.5).

Everything is computed in chunks of partial vertices, so memory stays bounded
(``chunk_bytes``, 256 MiB by default) and the dense ``n_f × n_p`` matrix never
exists. Rules:

* ``"softmax"``: the paper's rule, with optional L2-normalised features and a
  temperature ``tau`` (``logits = F_f F_pᵀ / tau``). ``normalize=False, tau=1,
  c=0.02`` is the paper's literal reading (preset :meth:`AnchorConfig.paper`).
* ``"mnn"``: mutual nearest neighbours in cosine similarity: full vertex ``i`` is
  an anchor when some partial vertex ``j`` has ``i`` as its nearest full vertex and
  ``j`` is ``i``'s nearest partial vertex.

Each anchor ``i`` comes with a partner, its most similar partial vertex. The field
fits every anchor, so a cluster of wrong anchors becomes a wrong piece of the region;
:func:`consistent_anchors` keeps the anchors whose pairs agree with the dominant
near-isometric set: the graph distance between two anchors on the full shape should
match the distance between their partners on the partial shape (spectral matching,
Leordeanu & Hebert, ICCV 2005). The kept anchors cluster where the features are
distinctive; :func:`spread_anchors` spreads them over the whole part by geodesic
multilateration: each partial vertex goes to the full vertex whose graph distances to
landmark anchors best agree with its own distances to their partners, and that map's
image joins the anchors. Measured in docs/anchors.md.

The functions here that need graph distances take ``distances``, a pair's
:func:`pair_distances`: calls on one pair that share it compute each source's
distances once (the filter and every round of the spreading ask for many of the same
sources). Without it each call makes its own.
"""

from __future__ import annotations

import contextlib
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import torch

from partialmatch.geometry import DistanceWorker, GraphDistances, WorkerSlot

AnchorRule = Literal["softmax", "mnn"]

#: graph distances on a pair's (full, part) meshes, shared by the calls on that pair
Distances = tuple[GraphDistances, GraphDistances]


def pair_distances(full, part, worker: DistanceWorker | WorkerSlot | None = None) -> Distances:
    """Fresh :class:`~partialmatch.geometry.GraphDistances` for ``full`` and ``part``:
    pass them to this module's functions that take ``distances`` so that calls on one
    pair compute each source's distances once. ``worker``: a
    :class:`~partialmatch.geometry.DistanceWorker` computing about half of their rows
    in a second process (the same numbers), or a matcher's
    :class:`~partialmatch.geometry.WorkerSlot`, asked for one with torch's thread count
    and the pair's larger vertex count."""
    if isinstance(worker, WorkerSlot):
        worker = worker.get(torch.get_num_threads(), max(full.n_verts, part.n_verts))
    return GraphDistances(full, worker=worker), GraphDistances(part, worker=worker)


@dataclass(frozen=True)
class AnchorConfig:
    """How anchors are chosen.

    Attributes:
        rule: ``"softmax"`` (paper) or ``"mnn"`` (mutual nearest neighbours).
        c: threshold on ``(P 1)_i`` for the softmax rule (paper sec. 4.5: 0.02).
        normalize: L2-normalise each vertex's feature vector first.
        tau: softmax temperature (1 = the paper's).
        min_anchors: if fewer anchors than this are found, ``c`` is lowered
            (halved repeatedly) until enough are, and the result says so.
        chunk_bytes: memory bound for one chunk of the similarity matrix.
    """

    rule: AnchorRule = "mnn"
    c: float = 0.02
    normalize: bool = True
    tau: float = 1.0
    min_anchors: int = 10
    chunk_bytes: int = 256 * 2 ** 20

    @classmethod
    def paper(cls) -> "AnchorConfig":
        """The literal reading of paper sec. 4.2/4.5: raw features, softmax, c = 0.02."""
        return cls(rule="softmax", c=0.02, normalize=False, tau=1.0)

    def with_(self, **kw) -> "AnchorConfig":
        return replace(self, **kw)


@dataclass(frozen=True)
class Anchors:
    """Anchors on the full shape.

    Attributes:
        mask: ``(n_full,)`` bool, the anchors.
        score: ``(n_full,)`` the rule's confidence (softmax: ``(P 1)_i``; mnn: the
            cosine similarity of the mutual pair, 0 elsewhere).
        nearest_full: ``(n_part,)`` each partial vertex's most similar full vertex.
        nearest_similarity: ``(n_part,)`` its similarity.
        c_used: the threshold actually used (after any adaptive lowering).
        notes: what happened that a user should know (e.g. the fallback).
        partner: ``(n_full,)`` each full vertex's most similar partial vertex (for an
            mnn anchor: its mutual partner).
        spread_map: ``(n_part,)`` after :func:`spread_anchors`, each partial vertex's
            full vertex by multilateration (−1: not spread); its image is in ``mask``.
    """

    mask: np.ndarray
    score: np.ndarray
    nearest_full: np.ndarray
    nearest_similarity: np.ndarray
    c_used: float | None
    notes: tuple[str, ...] = ()
    partner: np.ndarray | None = None
    spread_map: np.ndarray | None = None


def _prepare(F: np.ndarray | torch.Tensor, normalize: bool) -> torch.Tensor:
    with warnings.catch_warnings():
        # a read-only array (a matcher's kept full-shape features) is only read here and
        # by the callers of this function; torch warns that it cannot mark a tensor read-only
        warnings.filterwarnings("ignore", message="The given NumPy array is not writable")
        t = torch.as_tensor(np.asarray(F) if not isinstance(F, torch.Tensor) else F).to(torch.float32)
    if t.ndim != 2:
        raise ValueError(f"features must be (n_verts, d), got shape {tuple(t.shape)}")
    if normalize:
        t = torch.nn.functional.normalize(t, dim=1, eps=1e-12)
    return t


def _chunks(n_full: int, n_part: int, chunk_bytes: int):
    # ~3 float32 temporaries of (n_full, chunk) live at once
    size = max(1, int(chunk_bytes // (12 * max(n_full, 1))))
    for s in range(0, n_part, size):
        yield s, min(n_part, s + size)


def max_over_rows(S: np.ndarray, block: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """``(S.max(axis=0), S.argmax(axis=0))`` of ``S`` ``(n, m)``: each column's largest
    value and the row of its first occurrence, ``(m,)`` each. numpy's arg-max down a
    column of a row-major matrix is not vectorised; here the rows are taken in blocks of
    ``block``, whose maxima are vectorised, and the arg-max is sought only inside the
    winning block."""
    n, m = S.shape
    nb = n // block
    if nb == 0:
        return S.max(axis=0), S.argmax(axis=0)
    B = S[: nb * block].reshape(nb, block, m)
    bm = B.max(axis=1)                                       # (nb, m) each block's maxima
    b = bm.argmax(axis=0)                                    # first block holding the maximum
    cols = np.arange(m)
    v = bm[b, cols]
    i = b * block + (B[b, :, cols] == v[:, None]).argmax(axis=1)   # first row in it
    if nb * block < n:                                       # the last rows, fewer than a block
        rest = S[nb * block:]
        vt, it = rest.max(axis=0), rest.argmax(axis=0)
        later = vt > v
        v, i = np.where(later, vt, v), np.where(later, it + nb * block, i)
    return v, i


def _block_maxima(S: np.ndarray, start: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Of a block ``S`` ``(m, c)`` of rows ``start:start + m``: each column's maximum and
    its row (:func:`max_over_rows`, the row counted from ``start``), and each row's
    arg-max column and maximum, ``(c,)``, ``(c,)``, ``(m,)``, ``(m,)``."""
    v, i = max_over_rows(S)
    i2 = S.argmax(axis=1)
    return v, i + start, i2, S[np.arange(S.shape[0]), i2]


def block_maxima(S: np.ndarray, pool: ThreadPoolExecutor | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_block_maxima` of ``S`` ``(n, c)``; with ``pool`` (a one-thread executor)
    the lower half of the rows in its thread while this one takes the upper half (numpy's
    reductions release the GIL, so both cores work; 0.039 → 0.020 s on a 10 000 × 5 000
    block, ``benchmarks/two_cores.py``). The same numbers: a column's maximum is the
    larger of the halves', the upper half's on ties, as its first occurrence is."""
    n = S.shape[0]
    if pool is None or n < 2048:
        return _block_maxima(S)
    h = (n // 32) * 16                                       # a whole number of max_over_rows' blocks
    low = pool.submit(_block_maxima, S[h:], h)
    va, ia, i2a, v2a = _block_maxima(S[:h])
    vb, ib, i2b, v2b = low.result()
    later = vb > va
    return np.where(later, vb, va), np.where(later, ib, ia), np.concatenate([i2a, i2b]), np.concatenate([v2a, v2b])


def similarity_stats(F_full, F_part, normalize: bool = True, tau: float = 1.0,
                     chunk_bytes: int = 256 * 2 ** 20, with_mass: bool = True) -> dict[str, np.ndarray]:
    """One chunked pass over ``S = F_f F_pᵀ / tau`` ``(n_full, n_part)``.

    Returns:
        ``mass`` ``(n_full,)``: ``(P 1)_i`` with ``P`` the column-wise softmax of S;
        ``nn_full`` ``(n_part,)``: argmax over full vertices per partial vertex, and
        ``nn_full_sim`` its similarity (of ``F_f F_pᵀ``, without ``tau``);
        ``nn_part`` ``(n_full,)``: argmax over partial vertices per full vertex, and
        ``nn_part_sim``. ``with_mass=False`` skips the softmax (``mass`` is then zeros).

    On the CPU the pass runs in numpy: its BLAS (OpenBLAS in numpy's wheels) took
    about half the time of torch's (MKL) for these products on this project's AMD
    processor, and switching between the two libraries' thread pools within a pass
    cost more than it saved (``benchmarks/blas_speed.py``; docs/status.md, stop 26).
    The softmax of the paper's rule (``with_mass``; not the default rule) is still torch's.
    Features on another device stay there (torch). Where torch may use two threads or
    more, each block's maxima are sought in two threads (:func:`block_maxima`; the same
    numbers).
    """
    Ff, Fp = _prepare(F_full, normalize), _prepare(F_part, normalize)
    if Ff.shape[1] != Fp.shape[1]:
        raise ValueError(f"feature sizes differ: full {Ff.shape[1]}, part {Fp.shape[1]}")
    if not (Ff.device.type == Fp.device.type == "cpu"):
        return _similarity_stats_torch(Ff, Fp, tau, chunk_bytes, with_mass)
    Ff, Fp = Ff.detach().numpy(), Fp.detach().numpy()
    nf, npart = Ff.shape[0], Fp.shape[0]
    mass = np.zeros(nf, dtype=np.float64)
    nn_full = np.empty(npart, dtype=np.int64)
    nn_full_sim = np.empty(npart, dtype=np.float32)
    best_part_sim = np.full(nf, -np.inf, dtype=np.float32)
    best_part = np.zeros(nf, dtype=np.int64)
    with contextlib.ExitStack() as stack:
        pool = stack.enter_context(ThreadPoolExecutor(1)) if torch.get_num_threads() >= 2 else None
        for s, e in _chunks(nf, npart, chunk_bytes):
            S = Ff @ Fp[s:e].T                               # (nf, chunk)
            nn_full_sim[s:e], nn_full[s:e], i2, v2 = block_maxima(S, pool)
            better = v2 > best_part_sim                      # ties keep the earlier chunk's
            best_part_sim[better], best_part[better] = v2[better], i2[better] + s
            if with_mass:
                mass += torch.softmax(torch.from_numpy(S / tau if tau != 1.0 else S), dim=0).sum(
                    dim=1, dtype=torch.float64).numpy()
    return {"mass": mass, "nn_full": nn_full, "nn_full_sim": nn_full_sim,
            "nn_part": best_part, "nn_part_sim": best_part_sim}


def _max_over_rows_torch(S: torch.Tensor, block: int = 16) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`max_over_rows` in torch: ``S.max(dim=0)`` (first rows on ties), by blocks of
    rows, as on the CPU torch's arg-max down a column is not vectorised (about 15× slower
    on a CUTS pair's similarity chunk)."""
    n, m = S.shape
    nb = n // block
    if nb == 0:
        return S.max(dim=0)
    B = S[: nb * block].view(nb, block, m)
    v, b = B.amax(dim=1).max(dim=0)
    cols = torch.arange(m, device=S.device)
    i = b * block + (B[b, :, cols] == v[:, None]).to(torch.uint8).argmax(dim=1)
    if nb * block < n:
        vt, it = S[nb * block:].max(dim=0)
        later = vt > v
        v, i = torch.where(later, vt, v), torch.where(later, it + nb * block, i)
    return v, i


def _similarity_stats_torch(Ff: torch.Tensor, Fp: torch.Tensor, tau: float, chunk_bytes: int,
                            with_mass: bool) -> dict[str, np.ndarray]:
    """:func:`similarity_stats` in torch, on the features' device."""
    dev = Ff.device
    nf, npart = Ff.shape[0], Fp.shape[0]
    mass = torch.zeros(nf, dtype=torch.float64, device=dev)
    nn_full = torch.empty(npart, dtype=torch.int64, device=dev)
    nn_full_sim = torch.empty(npart, dtype=torch.float32, device=dev)
    best_part_sim = torch.full((nf,), -torch.inf, device=dev)
    best_part = torch.zeros(nf, dtype=torch.int64, device=dev)
    with torch.no_grad():
        for s, e in _chunks(nf, npart, chunk_bytes):
            S = Ff @ Fp[s:e].T  # (nf, chunk)
            nn_full_sim[s:e], nn_full[s:e] = _max_over_rows_torch(S)
            v2, i2 = S.max(dim=1)
            better = v2 > best_part_sim
            best_part_sim = torch.where(better, v2, best_part_sim)
            best_part = torch.where(better, i2 + s, best_part)
            if with_mass:
                mass += torch.softmax(S / tau, dim=0).sum(dim=1, dtype=torch.float64)
    return {k: v.cpu().numpy() for k, v in (("mass", mass), ("nn_full", nn_full), ("nn_full_sim", nn_full_sim),
                                             ("nn_part", best_part), ("nn_part_sim", best_part_sim))}


def find_anchors(F_full, F_part, config: AnchorConfig = AnchorConfig(), stats: dict | None = None) -> Anchors:
    """Anchors on the full shape from per-vertex features.

    Args:
        F_full: ``(n_full, d)`` features of the full shape.
        F_part: ``(n_part, d)`` features of the partial shape.
        config: the rule and its parameters.
        stats: :func:`similarity_stats` of these features under ``config.normalize`` and
            ``config.tau`` (with the softmax mass if ``config.rule`` is ``"softmax"``),
            where the caller already has them; ``None``: computed here.

    A pair with fewer than ``config.min_anchors`` anchors is not an error: the
    softmax threshold is halved until enough are found (mnn falls back to the
    top-scoring full vertices of the softmax mass), and ``Anchors.notes`` says so.
    """
    st = stats if stats is not None else similarity_stats(F_full, F_part, config.normalize, config.tau,
                                                          config.chunk_bytes, with_mass=config.rule == "softmax")
    nf = len(st["mass"])
    notes: list[str] = []
    want = min(config.min_anchors, nf)
    if config.rule == "softmax":
        c = config.c
        mask = st["mass"] >= c
        while mask.sum() < want and c > 1e-12:
            c /= 2
            mask = st["mass"] >= c
        if c != config.c:
            notes.append(f"only {int((st['mass'] >= config.c).sum())} anchors at c={config.c:g}; lowered c to {c:.3g}")
        score = st["mass"]
    elif config.rule == "mnn":
        j = np.arange(len(st["nn_full"]))
        mutual = st["nn_part"][st["nn_full"]] == j
        mask = np.zeros(nf, dtype=bool)
        mask[st["nn_full"][mutual]] = True
        score = np.zeros(nf)
        score[st["nn_full"][mutual]] = st["nn_full_sim"][mutual]
        c = None
        if mask.sum() < want:
            # fall back to the full vertices most often chosen as a nearest neighbour
            votes = np.bincount(st["nn_full"], minlength=nf)
            top = np.argsort(-votes, kind="stable")[:want]
            notes.append(f"only {int(mask.sum())} mutual nearest neighbours; added the {want} full vertices "
                         "chosen most often as a partial vertex's nearest neighbour")
            mask[top] = True
    else:
        raise ValueError(f"unknown anchor rule {config.rule!r} (use 'softmax' or 'mnn')")
    return Anchors(mask=mask, score=score, nearest_full=st["nn_full"], nearest_similarity=st["nn_full_sim"],
                   c_used=c, notes=tuple(notes), partner=st["nn_part"])


# ---------------------------------------------------------------- geometric consistency

@dataclass(frozen=True)
class ConsistencyConfig:
    """The geometric-consistency filter of :func:`consistent_anchors`.

    Attributes:
        samples: anchors (farthest-point sample on the full shape) from which graph
            distances are computed on both shapes; the others are scored against them.
        sigma: tolerance on ``d_full − d_part``, in units of ``sqrt(full area)``
            (the pair is normalised to full area 1). Chosen on CUTS training pairs
            (``benchmarks/tune_consistency.py``, docs/anchors.md).
        slack: the tolerance on ``d_part − d_full`` is ``slack · sigma``: on a part cut
            from the full shape a shortest path can only get longer (it may have to go
            around the cut), never shorter. 10 chosen on CUTS training pairs (1: 0.776
            mean IoU, 3: 0.801, 10: 0.811, no filter: 0.784).
        keep: an anchor stays when its consistency is at least ``keep`` times the
            reference (the median consistency of the dominant sampled anchors).
        min_anchors: never fewer than this many (the most consistent are kept).
        iterations: power iterations for the dominant set.
        seed: the farthest-point sample's first anchor.
        candidates: how many competing consistent sets to weigh. The first is the
            dominant set of the samples; each next one is the dominant set of the
            samples that no earlier set keeps. The set that keeps the most anchors
            (of all of them, not only the samples) wins. ``1``: the dominant set of the
            samples, which weighs the anchors' extent rather than their number.
    """

    samples: int = 64
    sigma: float = 0.02
    slack: float = 10.0
    keep: float = 0.85
    min_anchors: int = 10
    iterations: int = 100
    seed: int = 0
    candidates: int = 1


def farthest_points(points: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """Indices of ``n`` of ``points`` ``(m, 3)`` chosen by farthest-point sampling
    (Euclidean), the first at random from ``seed``; sorted, ``(min(n, m),)``."""
    m = len(points)
    n = min(n, m)
    if n <= 0:
        return np.zeros(0, dtype=np.int64)
    sel = [int(np.random.default_rng(seed).integers(m))]
    d = np.linalg.norm(points - points[sel[0]], axis=1)
    for _ in range(n - 1):
        i = int(d.argmax())
        sel.append(i)
        d = np.minimum(d, np.linalg.norm(points - points[i], axis=1))
    return np.sort(np.asarray(sel, dtype=np.int64))


def landmark_distances(full, part, pairs_full: np.ndarray, pairs_part: np.ndarray, n: int, seed: int = 0,
                       distances: Distances | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Graph distances from ``n`` landmark pairs on both shapes.

    The landmarks are a farthest-point sample (on the full shape, from ``seed``) of the
    pairs ``pairs_full`` ``(k,)`` / ``pairs_part`` ``(k,)``. Returns ``s`` ``(m,)`` their
    indices into the pairs, ``Df`` ``(m, n_full)`` and ``Dp`` ``(m, n_part)`` the distances
    from them on each shape (a large finite value across components), and ``comp``
    ``(n_part,)`` each partial vertex's connected component. ``distances``: the pair's
    :func:`pair_distances`, to share rows with other calls on it.
    """
    dist_full, dist_part = distances or pair_distances(full, part)
    s = farthest_points(full.vertices[pairs_full], n, seed)
    far = 10.0 * float(np.ptp(full.vertices, axis=0).max())
    return s, dist_full(pairs_full[s], unreachable=far), dist_part(pairs_part[s], unreachable=far), \
        dist_part.components


def pair_consistency(full, part, pairs_full: np.ndarray, pairs_part: np.ndarray,
                     config: ConsistencyConfig = ConsistencyConfig(), distances: Distances | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """How well each correspondence pair agrees with the dominant near-isometric set.

    Args:
        full, part: the two meshes (:class:`partialmatch.mesh.Mesh`, the pair normalised).
        pairs_full: ``(n,)`` full vertices; pairs_part: ``(n,)`` their partial partners.
        distances: the pair's :func:`pair_distances`, to share rows with other calls.
    Returns:
        ``score`` ``(n,)``: each pair's weighted mean of ``exp(-r² / 2t²)``, with
        ``r = d_p(s', j) − d_f(s, i)`` and ``t = σ`` (``slack · σ`` where ``r > 0``), over
        the sampled pairs ``(s, s')`` whose partner lies in the same connected component
        of the part, weighted by the leading eigenvector of those samples' own
        consistency matrix (of the competing sets of ``config.candidates``, the one that
        keeps the most pairs); and ``reference`` ``(n,)``: the median score of the dominant
        half of those samples. Pairs in a component of the part with fewer than three
        samples cannot be judged: their score equals their reference.
    """
    pf, pp = np.asarray(pairs_full, np.int64), np.asarray(pairs_part, np.int64)
    s, Df, Dp, comp = landmark_distances(full, part, pf, pp, config.samples, config.seed, distances)
    comp = comp[pp]                                              # (n,) component of each partner
    score, ref = np.ones(len(pf)), np.ones(len(pf))
    for c in np.unique(comp):
        rows = np.flatnonzero(comp[s] == c)                      # this component's samples
        if len(rows) < 3:
            continue
        members = np.flatnonzero(comp == c)
        own = np.searchsorted(members, s[rows])                  # the samples among the members
        r = Dp[rows][:, pp[members]] - Df[rows][:, pf[members]]     # partial minus full
        tol = np.where(r > 0, config.slack * config.sigma, config.sigma)
        K_all = np.exp(-r ** 2 / (2.0 * tol ** 2))                 # (n_samples, n_members)
        K = K_all[:, own]
        K = 0.5 * (K + K.T)
        np.fill_diagonal(K, 0.0)
        best, free = None, np.ones(len(rows), dtype=bool)          # samples no set has kept yet
        for _ in range(max(int(config.candidates), 1)):
            if free.sum() < 3:
                break
            x = _dominant_vector(K * np.outer(free, free), free, config.iterations)
            if best is not None and not (x > 0).any():           # the rest agree with nothing
                break
            sc = (x / max(x.sum(), 1e-300)) @ K_all                 # (n_members,)
            rf = float(np.median(sc[own][free & (x >= np.median(x[free]))]))
            kept = sc >= config.keep * rf
            if best is None or kept.sum() > best[2].sum():
                best = (sc, rf, kept)
            free &= ~kept[own]
        score[members], ref[members] = best[0], best[1]
    return score, ref


def _dominant_vector(K: np.ndarray, active: np.ndarray, iterations: int) -> np.ndarray:
    """Leading eigenvector ``(m,)`` of the non-negative symmetric ``K`` ``(m, m)`` by
    power iteration from the indicator of ``active`` ``(m,)`` (zero elsewhere)."""
    x = active.astype(np.float64)
    for _ in range(iterations):
        x = K @ x
        x /= np.linalg.norm(x) + 1e-300
    return x


def consistent_subset(full, part, pairs_full: np.ndarray, pairs_part: np.ndarray,
                      config: ConsistencyConfig = ConsistencyConfig(), distances: Distances | None = None
                      ) -> tuple[np.ndarray, str | None]:
    """Which correspondence pairs (``(n,)`` full vertices and their ``(n,)`` partial
    partners) agree with the dominant near-isometric set (:func:`pair_consistency`).

    Returns ``keep`` ``(n,)`` bool, at least ``min(n, config.min_anchors)`` of them (the
    most consistent), and a note when that floor was used (else ``None``).
    """
    n = len(pairs_full)
    if n <= config.min_anchors:
        return np.ones(n, dtype=bool), None
    score, ref = pair_consistency(full, part, pairs_full, pairs_part, config, distances)
    keep = score >= config.keep * ref
    if keep.sum() >= config.min_anchors:
        return keep, None
    note = (f"only {int(keep.sum())} of {n} anchors are geometrically consistent; "
            f"kept the {config.min_anchors} most consistent")
    keep = np.zeros(n, dtype=bool)
    keep[np.argsort(-score, kind="stable")[:config.min_anchors]] = True
    return keep, note


def consistent_anchors(full, part, anchors: Anchors, config: ConsistencyConfig = ConsistencyConfig(),
                       distances: Distances | None = None) -> Anchors:
    """``anchors`` less those whose pair (anchor, partner) disagrees with the dominant
    near-isometric set (:func:`consistent_subset`); at least ``config.min_anchors`` stay
    (``notes`` says when that floor was used)."""
    if anchors.partner is None:
        return anchors
    idx = np.flatnonzero(anchors.mask)
    keep, note = consistent_subset(full, part, idx, anchors.partner[idx], config, distances)
    mask = np.zeros_like(anchors.mask)
    mask[idx[keep]] = True
    return replace(anchors, mask=mask, notes=anchors.notes + ((note,) if note else ()))


# ---------------------------------------------------------------- spreading by multilateration

@dataclass(frozen=True)
class SpreadConfig:
    """Spreading the anchors over the part (:func:`spread_anchors`). Not in the paper.

    Attributes:
        landmarks: anchors (farthest-point sample on the full shape) whose graph
            distances place the partial vertices. 32 chosen with the 92–93-epoch fold
            models on CUTS training pairs (``benchmarks/tune_consistency.py``,
            docs/anchors.md: 16 gave 0.837, 32 0.841, no spreading 0.812 mean IoU over
            48 pairs); 64, with three rounds, since stop 27 (below).
        max_residual: a partial vertex joins only if the RMS difference of its distance
            signature and its image's is at most this (units of ``sqrt(full area)``);
            ``None``: every partial vertex (chosen: 0.04 gave 0.827, 0.08 0.836).
            Partial-to-partial spreading needs one (:mod:`partialmatch.p2p`).
        min_landmarks: a connected component of the part with fewer landmark partners
            than this is not spread.
        seed: the farthest-point sample's first landmark.
        rounds: ``2`` or more: the map's own pairs (image, partial vertex) are the next
            round's landmark candidates, so the landmarks spread over the whole part;
            every round's image joins the anchors and the last round's map is the map.
            2 raised the mean IoU on the 48 CUTS training pairs from 0.841 to 0.853
            and on the 120 held-out pairs from 0.728 to 0.740 (with the fold models of
            the time; docs/anchors.md; 3 rounds: 0.855, then not worth the time).
            With the fold models of stop 24 (trainable diffusion times), 64
            landmarks in 3 rounds passed a rule written first on the FAUST validation
            pairs and the three fold models' CUTS training pairs (mean IoU over the four
            sets 0.800 → 0.806; ``benchmarks/tune_spread.py``, docs/anchors.md), so the
            partial-to-full default is 64 × 3 since stop 27. Partial-to-partial keeps
            its own, 32 × 2 (:data:`partialmatch.p2p.P2P_SPREAD`).
        precision: the nearest-signature search's arithmetic: ``"float32"`` (the
            partial-to-full default since stop 30, and of the orientation search's own
            spreading since stop 32, ``benchmarks/tune_search_precision.py``) or
            ``"float64"`` (until then; partial-to-partial keeps it, not being in the
            rules). float32 takes about half the time of the search, the
            largest step of the anchor stage; the signatures are centred on the full
            shape's mean first, so less of float32's precision is lost to the common
            offset. It moves some partial vertices to a neighbour of their float64
            image, so it was put to a rule written before its rows
            (``benchmarks/tune_rounds.py``, docs/anchors.md): on the 40 FAUST validation
            pairs and 40 CUTS training pairs of each fold model the mean IoU over the
            four sets stayed 0.818 (0.8176 → 0.8178), no set more than 0.001 lower, and
            a CUTS training pair took 5.3 s against 6.3 s on one thread.
    """

    landmarks: int = 64
    max_residual: float | None = None
    min_landmarks: int = 3
    seed: int = 0
    rounds: int = 3
    precision: str = "float32"

    def __post_init__(self):
        if self.precision not in ("float64", "float32"):
            raise ValueError(f"SpreadConfig.precision must be 'float64' or 'float32', not {self.precision!r}")


def multilateration_map(full, part, pairs_full: np.ndarray, pairs_part: np.ndarray,
                        config: SpreadConfig = SpreadConfig(), distances: Distances | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
    """A point map part → full from correspondence pairs by geodesic multilateration.

    ``config.landmarks`` of the pairs (farthest-point sample of ``pairs_full`` ``(n,)``)
    give every vertex a signature: its graph distances to the landmarks on its own shape
    (``pairs_part`` ``(n,)`` are the partners on the part). Each partial vertex goes to the
    full vertex of nearest signature (Euclidean; searched in ``config.precision``), using
    the landmarks in its own connected component of the part. Near-isometry preserves the signatures; a cut lengthens some
    partial distances, which the other landmarks outvote.

    Returns ``map`` ``(n_part,)`` (−1 where a component has fewer than
    ``config.min_landmarks`` landmarks) and ``residual`` ``(n_part,)``, the RMS signature
    difference (``inf`` where unmapped).
    """
    from partialmatch.fmaps import nearest_rows

    pf, pp = np.asarray(pairs_full, np.int64), np.asarray(pairs_part, np.int64)
    out, residual = np.full(part.n_verts, -1, dtype=np.int64), np.full(part.n_verts, np.inf)
    if len(pf) < config.min_landmarks:
        return out, residual
    s, Df, Dp, comp = landmark_distances(full, part, pf, pp, config.landmarks, config.seed, distances)
    for c in np.unique(comp):
        rows = np.flatnonzero(comp[pp[s]] == c)
        if len(rows) < config.min_landmarks:
            continue
        members = np.flatnonzero(comp == c)
        # brute force, not a k-d tree: with a wrong map the partial signatures lie far
        # from every full one, and a 32-dimensional k-d tree then searched for minutes on
        # a 200k-vertex mesh (docs/robustness.md)
        sig_full, sig_part = Df[rows].T, Dp[rows][:, members].T
        if config.precision == "float32":
            centre = sig_full.mean(axis=0)
            j = nearest_rows(sig_part - centre, sig_full - centre, dtype=torch.float32)
        else:
            j = nearest_rows(sig_part, sig_full, dtype=torch.float64)
        out[members] = j
        residual[members] = np.linalg.norm(sig_full[j] - sig_part, axis=1) / np.sqrt(len(rows))
    return out, residual


def _mapped_samples(part, pmap: np.ndarray, n: int, seed: int) -> np.ndarray | None:
    """``n`` farthest-point samples ``(min(n, m),)`` of the ``m`` partial vertices that
    ``pmap`` ``(n_part,)`` maps (``pmap < 0``: not mapped); ``None`` when fewer than three."""
    mapped = np.flatnonzero(np.asarray(pmap) >= 0)
    return mapped[farthest_points(part.vertices[mapped], n, seed)] if len(mapped) >= 3 else None


def map_reversal(full, part, pmap: np.ndarray, n: int = 32, neighbours: int = 3, min_sine: float = 0.2,
                 seed: int = 0) -> float:
    """The fraction of small sample triangles whose orientation the point map part →
    full reverses: 0 for a map that keeps the surface's orientation, 1 for a mirror
    image (a part placed on its left-right symmetric counterpart by a reflection, which
    :func:`map_distortion` cannot tell from the right placement), about 0.5 for a
    scramble.

    Triangles join each of ``n`` farthest-point samples of the mapped partial vertices
    to two of its ``neighbours`` nearest samples (graph distance, one component); the
    orientation of one is the sign of ``(b − a) × (c − a) · normal(a)``, on the part with
    its vertex normals and on the full shape with the images under ``pmap`` ``(n_part,)``
    and the full shape's normal at ``a``'s image. Triangles thinner than ``min_sine`` (the
    sine of the angle at ``a``) on either shape are not counted. Both meshes' faces must
    be wound alike (as in one benchmark; the comparison is between maps of one pair).
    Invariant to rigid motions of either shape, not to a reflection of one. ``nan`` when
    no triangle counts."""
    from partialmatch.geometry import graph_distances, vertex_normals

    s = _mapped_samples(part, pmap, n, seed)
    if s is None:
        return float("nan")
    D = graph_distances(part, s)[:, s]
    np.fill_diagonal(D, np.inf)
    near = np.argsort(D, axis=1)[:, :neighbours]                      # (m, neighbours)
    j, k = np.triu_indices(near.shape[1], 1)                          # every two of the neighbours
    a = np.repeat(np.arange(len(s)), len(j))
    b, c = near[:, j].ravel(), near[:, k].ravel()
    ok = np.isfinite(D[a, b]) & np.isfinite(D[a, c])

    def sines(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        u, w = points[b] - points[a], points[c] - points[a]
        area = np.einsum("ij,ij->i", np.cross(u, w), normals[a])
        return area / np.maximum(np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1), 1e-300)

    sp = sines(part.vertices[s], vertex_normals(part)[s])
    sf = sines(full.vertices[pmap[s]], vertex_normals(full)[pmap[s]])
    ok &= (np.abs(sp) >= min_sine) & (np.abs(sf) >= min_sine)
    return float(np.mean(np.sign(sp[ok]) != np.sign(sf[ok]))) if ok.any() else float("nan")


def map_distortion(full, part, pmap: np.ndarray, n: int = 64, seed: int = 0,
                   distances: Distances | None = None) -> float:
    """How far a point map part → full is from an isometry: the mean ``|d_part − d_full|``
    over the pairs of ``n`` farthest-point samples of the mapped partial vertices (graph
    distances between the samples on the part, and between their images under ``pmap``
    ``(n_part,)`` on the full shape; pairs in one connected component of each), over
    the mean ``d_part``. 0 for an isometry; a part placed on the wrong limb or turned
    inside out scores high (a symmetric placement, an isometry too, does not). ``inf``
    when fewer than three partial vertices are mapped (``pmap < 0``: not mapped).
    ``distances``: the pair's :func:`pair_distances`, to share rows with other calls."""
    s = _mapped_samples(part, pmap, n, seed)
    if s is None:
        return float("inf")
    dist_full, dist_part = distances or pair_distances(full, part)
    Dp = dist_part(s)[:, s]
    Df = dist_full(pmap[s])[:, pmap[s]]
    ok = np.isfinite(Dp) & np.isfinite(Df) & ~np.eye(len(s), dtype=bool)
    if ok.sum() < 3 or Dp[ok].mean() <= 0:
        return float("inf")
    return float(np.abs(Dp[ok] - Df[ok]).mean() / Dp[ok].mean())


def spread_image(full, part, pairs_full: np.ndarray, pairs_part: np.ndarray,
                 config: SpreadConfig = SpreadConfig(), distances: Distances | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The part placed on the full shape by :func:`multilateration_map` from the pairs
    ``pairs_full`` ``(k,)`` / ``pairs_part`` ``(k,)``, in ``config.rounds`` rounds (each
    later round takes the previous round's placed vertices and their images as its
    pairs), keeping the partial vertices whose residual is at most
    ``config.max_residual`` (all when ``None``).

    Returns ``map`` ``(n_part,)``, the last round's (−1: not placed), and ``image``
    ``(n_full,)`` bool, every round's placed images (all ``False``: nothing placed).
    """
    image = np.zeros(full.n_verts, dtype=bool)
    out = np.full(part.n_verts, -1, dtype=np.int64)
    pf, pp = np.asarray(pairs_full, np.int64), np.asarray(pairs_part, np.int64)
    distances = distances or pair_distances(full, part)          # the rounds share their rows
    for _ in range(max(int(config.rounds), 1)):
        T, residual = multilateration_map(full, part, pf, pp, config, distances)
        ok = T >= 0
        if config.max_residual is not None:
            ok &= residual <= config.max_residual
        if not ok.any():
            break
        image[T[ok]] = True
        out = np.where(ok, T, -1)
        pp = np.flatnonzero(ok)
        pf = T[pp]
    return out, image


def spread_anchors(full, part, anchors: Anchors, config: SpreadConfig = SpreadConfig(),
                   distances: Distances | None = None) -> Anchors:
    """``anchors`` plus the image of the part under :func:`spread_image` from the
    anchors and their partners. Sparse clustered anchors become a cover of the region
    that the field then smooths. With fewer than ``config.min_landmarks`` anchors
    nothing is added and ``notes`` says so."""
    if anchors.partner is None:
        return anchors
    idx = np.flatnonzero(anchors.mask)
    T, image = spread_image(full, part, idx, anchors.partner[idx], config, distances)
    if not image.any():
        return replace(anchors, notes=anchors.notes + (
            f"the anchors were not spread: no partial vertex could be placed from {len(idx)} anchors",))
    return replace(anchors, mask=anchors.mask | image, spread_map=T)
