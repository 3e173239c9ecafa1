"""Correspondences from a partial shape to a full shape, their file formats, and the
ground-truth region (the paper's indicator ``o`` on the full shape).

One in-memory type, :class:`Correspondence`: for each partial vertex a point on the
full surface given as three full-shape vertex indices and barycentric weights.

Conventions:
    * A vertex match ``v`` is stored as vertices ``(v, v, v)`` and weights ``(1, 0, 0)``.
    * "No match" is the row vertices ``(-1, -1, -1)``, weights ``(0, 0, 0)``.
    * A surface point on triangle ``(a, b, c)`` is vertices ``(a, b, c)`` with the
      weights as given (they are not renormalised; SHREC'16 rows sum to 1 up to
      rounding).

The file readers return correspondences in the files' ORIGINAL vertex numbering
(rows = the partial file's vertices, indices = the full file's vertices);
:meth:`Correspondence.restrict` maps them onto the cleaned meshes of
:func:`partialmatch.io.read_mesh`.

File formats:
    * SHREC'16 ``.baryc_gt`` / ``.baryc_gt_sym`` (:func:`read_baryc_gt`): one row per
      partial vertex, ``tri w1 w2 w3`` with ``tri`` the 1-based index of a triangle
      of the null shape's faces AS IN THE FILE (before cleaning).
    * PFARM / DPFM ``.map`` (:func:`read_map`, :func:`write_map`): one 0-based full
      vertex index per line, ``-1`` = no match.
    * ``.vts`` (:func:`read_vts`): one 1-based vertex index per line.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.spatial import cKDTree

from partialmatch.errors import CorrespondenceError
from partialmatch.io import atomic_path
from partialmatch.mesh import Mesh, mean_edge_length


@dataclass(frozen=True, eq=False)
class Correspondence:
    """A map from the ``n_p`` partial vertices to points on a full shape with ``n_full`` vertices.

    Attributes:
        vertices: ``(n_p, 3)`` int64 full-shape vertex indices; a row of ``-1`` = no match.
        weights: ``(n_p, 3)`` float64 barycentric weights (``(1, 0, 0)`` for a vertex
            match, ``(0, 0, 0)`` for no match).
        n_full: number of vertices of the full shape the indices refer to.
    """

    vertices: np.ndarray
    weights: np.ndarray
    n_full: int

    def __post_init__(self) -> None:
        v = np.ascontiguousarray(self.vertices, dtype=np.int64)
        w = np.ascontiguousarray(self.weights, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3 or w.shape != v.shape:
            raise ValueError(f"vertices and weights must both have shape (n, 3), got {v.shape} and {w.shape}")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "n_full", int(self.n_full))

    def __len__(self) -> int:
        return int(self.vertices.shape[0])

    def __repr__(self) -> str:
        return f"Correspondence(n_part={len(self)}, n_full={self.n_full}, matched={int(self.matched.sum())})"

    @property
    def matched(self) -> np.ndarray:
        """``(n_p,)`` bool: the partial vertices that have a match."""
        return (self.vertices >= 0).all(axis=1)

    def nearest_vertex(self) -> np.ndarray:
        """``(n_p,)`` int64: the full vertex with the largest weight (first on ties), -1 = no match."""
        j = np.argmax(self.weights, axis=1)
        out = self.vertices[np.arange(len(self)), j].copy()
        out[~self.matched] = -1
        return out

    def points(self, full_vertices: np.ndarray) -> np.ndarray:
        """``(n_p, 3)`` the corresponding points on the full shape; NaN rows for no match."""
        full_vertices = np.asarray(full_vertices, dtype=np.float64)
        if len(full_vertices) != self.n_full:
            raise ValueError(f"correspondence is into {self.n_full} vertices, got {len(full_vertices)}")
        m = self.matched
        out = np.full((len(self), 3), np.nan)
        out[m] = np.einsum("pk,pkd->pd", self.weights[m], full_vertices[self.vertices[m]])
        return out

    # ------------------------------------------------------------------ constructors

    @staticmethod
    def from_vertex_indices(idx: np.ndarray, n_full: int) -> "Correspondence":
        """Vertex-to-vertex map: ``idx`` ``(n_p,)`` full vertex per partial vertex, -1 = no match."""
        idx = np.asarray(idx).astype(np.int64).reshape(-1)
        if len(idx) and (idx.max() >= n_full or idx.min() < -1):
            raise ValueError(f"vertex indices must lie in [-1, {n_full}), got [{idx.min()}, {idx.max()}]")
        v = np.repeat(idx[:, None], 3, axis=1)
        w = np.zeros((len(idx), 3))
        w[idx >= 0, 0] = 1.0
        return Correspondence(v, w, n_full)

    @staticmethod
    def from_barycentric(tri: np.ndarray, weights: np.ndarray, faces: np.ndarray, n_full: int) -> "Correspondence":
        """Surface points: ``tri`` ``(n_p,)`` 0-based rows of ``faces`` ``(m, 3)`` (-1 = no
        match), ``weights`` ``(n_p, 3)`` barycentric weights on that triangle."""
        tri = np.asarray(tri).astype(np.int64).reshape(-1)
        weights = np.asarray(weights, dtype=np.float64).reshape(len(tri), 3)
        faces = np.asarray(faces, dtype=np.int64)
        if len(tri) and (tri.max() >= len(faces) or tri.min() < -1):
            raise ValueError(f"triangle indices must lie in [-1, {len(faces)}), got [{tri.min()}, {tri.max()}]")
        ok = tri >= 0
        v = np.full((len(tri), 3), -1, dtype=np.int64)
        v[ok] = faces[tri[ok]]
        w = np.where(ok[:, None], weights, 0.0)
        return Correspondence(v, w, n_full)

    def restrict(self, part: Mesh, full: Mesh) -> "Correspondence":
        """This correspondence (in the ORIGINAL numbering of both files) on the cleaned
        meshes: rows picked by ``part.vertex_map``, indices mapped through
        ``full.original_to_current()``. A row whose positive-weight vertex was removed
        from ``full`` becomes no match; a removed vertex with zero weight is replaced by
        a kept vertex of the same row."""
        if len(self) != part.n_original_vertices:
            raise CorrespondenceError(f"correspondence has {len(self)} rows, partial shape had "
                                      f"{part.n_original_vertices} vertices", part.name or None)
        if self.n_full != full.n_original_vertices:
            raise CorrespondenceError(f"correspondence is into {self.n_full} vertices, full shape had "
                                      f"{full.n_original_vertices} vertices", full.name or None)
        rows = np.arange(len(self)) if part.vertex_map is None else part.vertex_map
        v, w = self.vertices[rows], self.weights[rows]
        inv = full.original_to_current()
        nv = np.where(v >= 0, inv[np.maximum(v, 0)], -1)
        lost = (nv < 0) & (v >= 0)
        bad = (lost & (w > 0)).any(axis=1) | (v < 0).any(axis=1)
        # zero-weight removed vertex: substitute the row's best kept vertex
        best = nv[np.arange(len(nv)), np.argmax(np.where(nv >= 0, w, -np.inf), axis=1)]
        nv = np.where(lost, best[:, None], nv)
        nv[bad] = -1
        w = np.where(bad[:, None], 0.0, w)
        return Correspondence(nv, w, full.n_verts)


# ----------------------------------------------------------------------------- readers


def _read_table(path: str | os.PathLike, ncols: int, kind: str) -> np.ndarray:
    """Parse a whitespace table with ``ncols`` numeric columns, ``(rows, ncols)`` float64."""
    path = Path(path)
    if not path.exists():
        raise CorrespondenceError("no such file", path)
    if path.is_dir():
        raise CorrespondenceError("is a folder, not a correspondence file", path)
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise CorrespondenceError(f"{kind} file is not text", path) from None
    rows = [ln.split() for ln in text.splitlines()]
    rows = [r for r in rows if r and not r[0].startswith("#")]
    if not rows:
        raise CorrespondenceError("empty file", path)
    out = np.empty((len(rows), ncols))
    for i, r in enumerate(rows):
        if len(r) != ncols:
            raise CorrespondenceError(f"line {i + 1} has {len(r)} columns, a {kind} file has {ncols}", path)
        try:
            out[i] = [float(t) for t in r]
        except ValueError:
            raise CorrespondenceError(f"non-numeric value on line {i + 1}: {' '.join(r)[:40]!r}", path) from None
    if not np.isfinite(out).all():
        i = int(np.argmax(~np.isfinite(out).all(axis=1)))
        raise CorrespondenceError(f"NaN or infinite value on line {i + 1}", path)
    return out


def _as_index(col: np.ndarray, path, what: str) -> np.ndarray:
    if np.any(col != np.round(col)):
        i = int(np.argmax(col != np.round(col)))
        raise CorrespondenceError(f"{what} on line {i + 1} is not an integer: {col[i]}", path)
    return col.astype(np.int64)


def _check_length(n: int, n_part: int | None, path) -> None:
    if n_part is not None and n != n_part:
        raise CorrespondenceError(f"file has {n} rows but the partial shape has {n_part} vertices", path)


def read_baryc_gt(path: str | os.PathLike, full: Mesh, n_part: int | None = None) -> Correspondence:
    """Read a SHREC'16 ``.baryc_gt`` / ``.baryc_gt_sym`` file.

    Rows ``tri w1 w2 w3``: ``tri`` is 1-based into the null shape's faces as in its
    file (``full.original_faces`` when cleaning changed them, else ``full.faces``).
    Returns the correspondence in ORIGINAL numbering (``n_full = full.n_original_vertices``);
    apply :meth:`Correspondence.restrict` for the cleaned meshes.

    Raises:
        CorrespondenceError: unreadable, wrong column count, non-numeric, triangle
            index out of range, or ``n_part`` given and the row count differs.
    """
    tab = _read_table(path, 4, "baryc_gt")
    _check_length(len(tab), n_part, path)
    faces = full.original_faces if full.original_faces is not None else full.faces
    tri = _as_index(tab[:, 0], path, "triangle index")
    if tri.min() < 1 or tri.max() > len(faces):
        i = int(np.argmax((tri < 1) | (tri > len(faces))))
        raise CorrespondenceError(f"triangle index {tri[i]} on line {i + 1} out of range 1..{len(faces)} "
                                  f"(1-based, {full.name or 'full shape'})", path)
    return Correspondence.from_barycentric(tri - 1, tab[:, 1:], faces, full.n_original_vertices)


def _read_index_file(path, n_full: int, n_part: int | None, base: int, kind: str) -> Correspondence:
    tab = _read_table(path, 1, kind)
    _check_length(len(tab), n_part, path)
    idx = _as_index(tab[:, 0], path, "vertex index") - base
    lo = -1 if base == 0 else 0
    bad = (idx < lo) | (idx >= n_full)
    if bad.any():
        i = int(np.argmax(bad))
        raise CorrespondenceError(f"vertex index {idx[i] + base} on line {i + 1} out of range for {n_full} "
                                  f"vertices ({base}-based)", path)
    return Correspondence.from_vertex_indices(idx, n_full)


def read_map(path: str | os.PathLike, n_full: int, n_part: int | None = None) -> Correspondence:
    """Read a PFARM/DPFM ``.map`` file: one 0-based full vertex index per line, -1 = no match."""
    return _read_index_file(path, n_full, n_part, 0, "map")


def read_vts(path: str | os.PathLike, n_full: int, n_part: int | None = None) -> Correspondence:
    """Read a ``.vts`` file: one 1-based full vertex index per line."""
    return _read_index_file(path, n_full, n_part, 1, "vts")


def write_map(path: str | os.PathLike, corr: Correspondence | np.ndarray) -> Path:
    """Write a 0-based ``.map`` file (nearest vertex per row, -1 = no match), atomically."""
    idx = corr.nearest_vertex() if isinstance(corr, Correspondence) else np.asarray(corr).astype(np.int64)
    path = Path(path)
    with atomic_path(path) as tmp:
        np.savetxt(tmp, idx.reshape(-1), fmt="%d")
    return path


# ----------------------------------------------------------------------------- ground-truth region


def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Euclidean distance ``(n,)`` from points ``p`` ``(n, 3)`` to triangles ``(a, b, c)``
    (each ``(n, 3)``), exact (closest point by Voronoi region, Ericson 2005 sec. 5.1.5).
    Degenerate triangles are handled (distance to their segments)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(1), (ac * ap).sum(1)
    bp = p - b
    d3, d4 = (ab * bp).sum(1), (ac * bp).sum(1)
    cp = p - c
    d5, d6 = (ab * cp).sum(1), (ac * cp).sum(1)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    with np.errstate(divide="ignore", invalid="ignore"):
        v = vb / denom
        w = vc / denom
    q = a + v[:, None] * ab + w[:, None] * ac            # interior projection
    inside = (va >= 0) & (vb >= 0) & (vc >= 0) & (denom > 0)

    def seg(x, y):
        d = y - x
        dd = (d * d).sum(1)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.clip(((p - x) * d).sum(1) / dd, 0.0, 1.0)
        t = np.where(dd > 0, t, 0.0)
        return np.linalg.norm(p - (x + t[:, None] * d), axis=1)

    d_edges = np.minimum(np.minimum(seg(a, b), seg(b, c)), seg(c, a))
    d_in = np.linalg.norm(p - q, axis=1)
    return np.where(inside, np.minimum(d_in, d_edges), d_edges)


def default_tolerance(full: Mesh) -> float:
    """The default ``tol`` of :func:`gt_region`: half the full shape's mean edge length."""
    return 0.5 * mean_edge_length(full)


def gt_region(full: Mesh, part: Mesh, corr: Correspondence, method: Literal["geometric", "image"] = "geometric",
              tol: float | None = None) -> np.ndarray:
    """The ground-truth region ``(n_full,)`` bool on ``full``: the part of the full
    shape that the partial shape covers (the paper's indicator ``o``).

    ``method="image"``: the full vertices that are some partial vertex's
    :meth:`~Correspondence.nearest_vertex`. Under-covers when the partial shape is
    coarser than the full one.

    ``method="geometric"`` (default): transport the partial surface onto the full
    shape (each matched partial vertex goes to its corresponding point; a partial
    triangle whose three vertices are matched becomes the triangle through their
    images) and mark the full vertices within ``tol`` (Euclidean, exact
    point-to-triangle distance) of the transported surface or of a transported
    point. Default ``tol`` = 0.5 × the full shape's mean edge length
    (:func:`default_tolerance`); scale-invariant.

    ``corr`` must be on the same (cleaned) meshes: ``len(corr) == part.n_verts``,
    ``corr.n_full == full.n_verts``.
    """
    if len(corr) != part.n_verts or corr.n_full != full.n_verts:
        raise ValueError(f"correspondence is {len(corr)} -> {corr.n_full}, meshes are "
                         f"{part.n_verts} -> {full.n_verts} vertices (use Correspondence.restrict)")
    region = np.zeros(full.n_verts, dtype=bool)
    if method == "image":
        nv = corr.nearest_vertex()
        region[nv[nv >= 0]] = True
        return region
    if method != "geometric":
        raise ValueError(f"unknown ground-truth method {method!r} (use 'geometric' or 'image')")
    tol = default_tolerance(full) if tol is None else float(tol)
    P = corr.points(full.vertices)                      # (n_p, 3), NaN = unmatched
    m = corr.matched
    if not m.any():
        return region
    tree = cKDTree(full.vertices)
    # transported points (covers matched vertices not in any fully matched triangle)
    for lst in tree.query_ball_point(P[m], r=tol, return_sorted=False):
        region[lst] = True
    F = part.faces[m[part.faces].all(axis=1)]
    if len(F) == 0:
        return region
    A, B, C = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
    cen = (A + B + C) / 3.0
    rad = np.sqrt(np.max(np.stack([((X - cen) ** 2).sum(1) for X in (A, B, C)]), axis=0))
    cand = tree.query_ball_point(cen, r=rad + tol, return_sorted=False)
    lens = np.fromiter((len(c) for c in cand), dtype=np.int64, count=len(cand))
    if lens.sum() == 0:
        return region
    fi = np.repeat(np.arange(len(F)), lens)
    vi = np.fromiter((j for c in cand for j in c), dtype=np.int64, count=int(lens.sum()))
    todo = ~region[vi]
    fi, vi = fi[todo], vi[todo]
    d = point_triangle_distance(full.vertices[vi], A[fi], B[fi], C[fi])
    region[vi[d <= tol]] = True
    return region


# ----------------------------------------------------------------------------- two partial shapes


def transfer_region(corr: Correspondence, region: np.ndarray) -> np.ndarray:
    """``(n_part,)`` bool: partial vertices whose GT point lies in ``region`` ``(n_full,)``
    bool of the null shape: the weights on region vertices sum to ``≥ ½``."""
    region = np.asarray(region, dtype=bool)
    if len(region) != corr.n_full:
        raise ValueError(f"region has {len(region)} entries, the correspondence is into {corr.n_full} vertices")
    m = corr.matched
    v = np.maximum(corr.vertices, 0)
    w = np.where(region[v] & m[:, None], corr.weights, 0.0).sum(axis=1)
    tot = np.where(m[:, None], corr.weights, 0.0).sum(axis=1)
    return m & (w >= 0.5 * np.maximum(tot, 1e-12))


def overlap_masks(null: Mesh, part1: Mesh, corr1: Correspondence, part2: Mesh, corr2: Correspondence,
                  tol: float | None = None, regions: tuple[np.ndarray, np.ndarray] | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Ground-truth overlap of two partial shapes of one null shape: ``(o1 (n1,), o2 (n2,))`` bool.

    ``corr1``/``corr2``: GT correspondences part -> null on the cleaned meshes.
    ``regions``: their precomputed :func:`gt_region` on the null shape (else computed
    with ``tol``). See :func:`transfer_region`; the definition in full is in :mod:`partialmatch.p2p`.
    """
    if regions is None:
        regions = (gt_region(null, part1, corr1, tol=tol), gt_region(null, part2, corr2, tol=tol))
    r1, r2 = regions
    return transfer_region(corr1, r2), transfer_region(corr2, r1)


def partial_to_partial(full: Mesh, corr1: Correspondence, corr2: Correspondence, mask1: np.ndarray) -> Correspondence:
    """Ground truth from partial shape 1 to partial shape 2 of one ``full`` (null) shape:
    each vertex of shape 1 in ``mask1`` ``(n1,)`` bool (its overlap with shape 2) maps to
    the vertex of shape 2 whose ground-truth point on ``full`` is nearest its own; the
    others are unmatched. ``corr1``/``corr2``: shape 1/2 -> ``full``. Returns a vertex
    correspondence into shape 2's ``len(corr2)`` vertices."""
    mask1 = np.asarray(mask1, dtype=bool)
    if mask1.shape != (len(corr1),):
        raise ValueError(f"mask1 has shape {mask1.shape}, shape 1 has {len(corr1)} vertices")
    mask1 = mask1 & corr1.matched
    to2 = np.full(len(corr1), -1, dtype=np.int64)
    have2 = np.flatnonzero(corr2.matched)
    if len(have2) and mask1.any():
        x1, x2 = corr1.points(full.vertices), corr2.points(full.vertices)
        to2[mask1] = have2[cKDTree(x2[have2]).query(x1[mask1])[1]]
    return Correspondence.from_vertex_indices(to2, len(corr2))
