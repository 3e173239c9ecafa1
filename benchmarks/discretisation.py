"""Discretisation benchmark: SHREC'16 CUTS with the partial shape re-meshed.

For each CUTS pair the partial shape is replaced by variants of its mesh and the
matcher is run on each, with the same full shape, features and settings:

    original          the file's mesh
    decimate_0.25     quadric decimation (fast_simplification) to 0.25x the vertices
    decimate_0.5      quadric decimation to 0.5x the vertices
    subdivide         one 1-to-4 midpoint subdivision (trimesh.remesh.subdivide):
                      4x the faces, about 4x the vertices (the factor is measured
                      and printed; a cut shape has a little less because its
                      boundary edges have one face)
    remesh            an approximately isotropic remesh at the original vertex
                      count, by clustering (ACVD-like, numpy/scipy only; see
                      :func:`isotropic_remesh`): a fine midpoint-subdivided copy
                      (trimesh.remesh.subdivide_to_size), Lloyd iterations of
                      graph-geodesic Voronoi cells around as many seeds as the
                      original has vertices, and the dual triangulation of the
                      cells. (Quadric decimation of a fine copy was tried first
                      and is not isotropic: edge-length CV ~0.5.)

The ground truth of a variant comes from the original partial's: each variant
vertex is projected to its closest point on the original partial surface
(triangle + barycentric weights); that point's image on the full shape is the
barycentric combination of the three corner vertices' ground-truth points,
projected back onto the full surface. The score is the area-weighted IoU on the
full shape (:func:`partialmatch.metrics.region_scores`) against the ground-truth
region of the variant (:meth:`partialmatch.datasets.Pair.gt_region`), exactly as
``partialmatch bench`` scores the original. ``gt_iou`` reports how much the
variant's ground-truth region differs from the original's (1 = not at all).

Features: ``--features network`` (default) runs ``lbo`` (DiffusionNet anchors + the
LBO field) with ``--checkpoint``, or, without one, the fold checkpoint that did not
train on the pair (the paper's three-fold protocol,
:func:`partialmatch.bench.checkpoint_for_pair`); ``--features wks`` runs
``wks+lbo`` (no training). ``--pfarm`` also runs the original PFARM pairs with the
same features and reports their mean IoU next to CUTS' (the issue's aim: PFARM
within 0.05 of CUTS; aim for the variants: a drop of at most 0.05 IoU each).

Usage (one thread)::

    OMP_NUM_THREADS=1 python benchmarks/discretisation.py [--limit N] [--stride K] [--features network|wks]
        [--checkpoint CKPT] [--pfarm] [--json docs/results/robustness_discretisation.json]

Finished pairs are appended to ``<json>.partial.jsonl`` and skipped when the same
command is run again (``--no-resume`` recomputes).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from partialmatch.correspondence import Correspondence
from partialmatch.matching import DEFAULT_REGION_SCALE, region_scale_option
from partialmatch.mesh import Mesh, boundary_vertices, clean, edges, face_areas, total_area

VARIANTS = ("original", "decimate_0.25", "decimate_0.5", "subdivide", "remesh")
AIM_DROP = 0.05          # the issue: a drop of at most 0.05 IoU per variant
AIM_PFARM_GAP = 0.05     # the issue: PFARM within 0.05 of SHREC'16 CUTS


@dataclass(frozen=True)
class RemeshConfig:
    """Settings of the isotropic remesh (:func:`isotropic_remesh`; choices of this
    benchmark, not the paper's)."""

    fine_factor: float = 1.0 / 3.0   # the fine copy's edges are <= fine_factor * target edge length
    lloyd_iterations: int = 10       # Lloyd rounds of the clustering
    seed: int = 0                    # of the initial seeds


# ----------------------------------------------------------------------------- closest points


def closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of ``p`` ``(n, 3)`` on triangles ``(a, b, c)`` (each ``(n, 3)``):
    ``(distance (n,), barycentric weights (n, 3))`` (Ericson 2005, sec. 5.1.5, vectorised)."""
    ab, ac, ap = b - a, c - a, p - a
    bp, cp = p - b, p - c
    d1, d2 = (ab * ap).sum(1), (ac * ap).sum(1)
    d3, d4 = (ab * bp).sum(1), (ac * bp).sum(1)
    d5, d6 = (ab * cp).sum(1), (ac * cp).sum(1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    n = len(p)
    with np.errstate(divide="ignore", invalid="ignore"):
        den = va + vb + vc
        v_in, w_in = vb / den, vc / den
        bary = np.stack([1 - v_in - w_in, v_in, w_in], axis=1)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        t_ac = d2 / (d2 - d6)
        t_ab = d1 / (d1 - d3)
    # Ericson's tests in reverse order, so that the first one that holds wins
    z = np.zeros(n)
    rules = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), np.stack([z, 1 - t_bc, t_bc], 1)),  # edge BC
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), np.stack([1 - t_ac, z, t_ac], 1)),            # edge AC
        ((d6 >= 0) & (d5 <= d6), np.stack([z, z, z + 1], 1)),                              # vertex C
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), np.stack([1 - t_ab, t_ab, z], 1)),            # edge AB
        ((d3 >= 0) & (d4 <= d3), np.stack([z, z + 1, z], 1)),                              # vertex B
        ((d1 <= 0) & (d2 <= 0), np.stack([z + 1, z, z], 1)),                               # vertex A
    ]
    for cond, w in rules:
        bary = np.where(cond[:, None], w, bary)
    bary = np.nan_to_num(bary, nan=1.0 / 3.0)
    q = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    return np.linalg.norm(p - q, axis=1), bary


def closest_points(mesh: Mesh, points: np.ndarray, n_candidates: int = 16) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of ``points`` ``(n, 3)`` on ``mesh``: ``(triangle (n,), weights
    (n, 3), distance (n,))``. Candidates: the ``n_candidates`` triangles with the
    nearest centroids and the triangles around the nearest vertex."""
    V, F = mesh.vertices, mesh.faces
    k = min(n_candidates, len(F))
    _, near_f = cKDTree(V[F].mean(1)).query(points, k=k)
    near_f = near_f.reshape(len(points), k)
    _, near_v = cKDTree(V).query(points)
    # faces around each vertex, padded to a fixed width with the first one
    order = np.argsort(F.ravel(), kind="stable")
    owner = F.ravel()[order]
    start = np.searchsorted(owner, np.arange(len(V)))
    count = np.bincount(owner, minlength=len(V))
    width = int(count.max())
    ring = order[np.minimum(start[:, None] + np.arange(width), len(order) - 1)] // 3
    ring = np.where(np.arange(width) < count[:, None], ring, ring[:, :1])
    cand = np.concatenate([near_f, ring[near_v]], axis=1)          # (n, k + width)
    m = cand.shape[1]
    P = np.repeat(points, m, axis=0)
    T = V[F[cand.ravel()]]
    d, w = closest_on_triangles(P, T[:, 0], T[:, 1], T[:, 2])
    d, w = d.reshape(-1, m), w.reshape(-1, m, 3)
    best = np.argmin(d, axis=1)
    rows = np.arange(len(points))
    return cand[rows, best], w[rows, best], d[rows, best]


# ----------------------------------------------------------------------------- variants


def _mesh(vertices: np.ndarray, faces: np.ndarray, name: str) -> Mesh:
    m = clean(np.asarray(vertices, np.float64), np.asarray(faces, np.int64), name=name, warn=False)
    return Mesh(m.vertices, m.faces, name)  # a fresh mesh, as if read from a file


def decimate_to(mesh: Mesh, n_verts: int, name: str | None = None) -> Mesh:
    """Quadric decimation (fast_simplification) to about ``n_verts`` vertices: one
    try at the proportional face count, one corrected try."""
    import fast_simplification

    target_f = mesh.n_faces * n_verts / mesh.n_verts
    out = mesh
    for _ in range(2):
        v, f = fast_simplification.simplify(mesh.vertices, mesh.faces.astype(np.int32),
                                            target_count=max(int(round(target_f)), 4))
        out = _mesh(v, f, name or f"{mesh.name}-dec{n_verts}")
        if abs(out.n_verts - n_verts) <= 0.02 * n_verts:
            break
        target_f *= n_verts / out.n_verts
    return out


def subdivide(mesh: Mesh) -> Mesh:
    """One 1-to-4 midpoint subdivision (trimesh.remesh.subdivide): same surface, 4x the faces."""
    import trimesh

    v, f = trimesh.remesh.subdivide(mesh.vertices, mesh.faces)
    return _mesh(v, f, f"{mesh.name}-sub")


def _graph(mesh: Mesh):
    """The edge graph of ``mesh`` weighted by edge length (sparse ``(n, n)``)."""
    import scipy.sparse as sp

    E = edges(mesh.faces)
    w = np.linalg.norm(mesh.vertices[E[:, 0]] - mesh.vertices[E[:, 1]], axis=1)
    n = mesh.n_verts
    return sp.coo_matrix((np.r_[w, w], (np.r_[E[:, 0], E[:, 1]], np.r_[E[:, 1], E[:, 0]])), shape=(n, n)).tocsr()


def _nearest_in_cluster(points: np.ndarray, labels: np.ndarray, targets: np.ndarray, allowed: np.ndarray
                        ) -> np.ndarray:
    """Per cluster ``c``, the index of the allowed point with label ``c`` nearest to
    ``targets[c]`` (``-1`` for a cluster with no allowed point)."""
    idx = np.flatnonzero(allowed & (labels >= 0))
    d = np.linalg.norm(points[idx] - targets[labels[idx]], axis=1)
    order = np.lexsort((d, labels[idx]))
    lab = labels[idx][order]
    first = np.r_[True, lab[1:] != lab[:-1]]
    out = np.full(len(targets), -1, dtype=np.int64)
    out[lab[first]] = idx[order][first]
    return out


def isotropic_remesh(mesh: Mesh, n_verts: int, config: RemeshConfig = RemeshConfig()) -> Mesh:
    """An approximately isotropic mesh of ``mesh``'s surface with about ``n_verts``
    vertices, by clustering (ACVD-like; Valette & Chassery 2004, with graph-geodesic
    Voronoi cells instead of their energy):

    1. a fine copy: midpoint subdivision until every edge is at most
       ``fine_factor × L`` (``L``: the edge length of an equilateral mesh with
       ``n_verts`` vertices and ``mesh``'s area), so every fine vertex lies on the
       original surface;
    2. ``n_verts`` seeds drawn at random (area-weighted, seeded), then
       ``lloyd_iterations`` rounds of: Voronoi cells on the fine mesh's edge graph
       (multi-source Dijkstra), each seed moved to the fine vertex of its cell nearest
       the cell's area-weighted centroid;
    3. the output's vertices are the seeds (on a boundary cell: the boundary vertex
       nearest the centroid of the cell's boundary vertices, so the cut stays where it
       was), and its triangles are the fine faces whose three vertices lie in three
       different cells (the dual of the Voronoi partition), with the fine face's
       orientation.
    """
    import trimesh
    from scipy.sparse.csgraph import dijkstra

    target_edge = float(np.sqrt(2.0 * total_area(mesh) / (np.sqrt(3.0) * n_verts)))
    v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=config.fine_factor * target_edge,
                                            max_iter=30)
    fine = _mesh(v, f, f"{mesh.name}-fine")
    X = fine.vertices
    area = np.bincount(fine.faces.ravel(), weights=np.repeat(face_areas(X, fine.faces) / 3, 3), minlength=len(X))
    G = _graph(fine)
    rng = np.random.default_rng(config.seed)
    seeds = np.unique(rng.choice(len(X), size=min(n_verts, len(X)), replace=False, p=area / area.sum()))

    def cells(seeds: np.ndarray) -> np.ndarray:
        """``(n_fine,)`` index into ``seeds`` of each fine vertex's graph-Voronoi cell (-1: unreachable)."""
        _, _, src = dijkstra(G, directed=False, indices=seeds, min_only=True, return_predecessors=True)
        pos = np.full(len(X), -1, dtype=np.int64)
        pos[seeds] = np.arange(len(seeds))
        return np.where(src >= 0, pos[np.maximum(src, 0)], -1)

    def centroids(labels: np.ndarray, k: int, mask: np.ndarray, weight: np.ndarray) -> np.ndarray:
        ok = mask & (labels >= 0)
        w = np.bincount(labels[ok], weights=weight[ok], minlength=k)
        c = np.stack([np.bincount(labels[ok], weights=weight[ok] * X[ok, j], minlength=k) for j in range(3)], axis=1)
        return c / np.maximum(w, 1e-300)[:, None]

    everywhere = np.ones(len(X), dtype=bool)
    for _ in range(config.lloyd_iterations):
        labels = cells(seeds)
        new = _nearest_in_cluster(X, labels, centroids(labels, len(seeds), everywhere, area), everywhere)
        new = np.unique(new[new >= 0])
        if len(new) == len(seeds) and (new == seeds).all():
            break
        seeds = new
    labels = cells(seeds)
    # representatives: boundary cells keep a boundary vertex
    onb = boundary_vertices(fine)
    rep = seeds.copy()
    if onb.any():
        brep = _nearest_in_cluster(X, labels, centroids(labels, len(seeds), onb, np.ones(len(X))), onb)
        rep = np.where(brep >= 0, brep, rep)
    L3 = labels[fine.faces]
    keep = (L3 >= 0).all(1) & (L3[:, 0] != L3[:, 1]) & (L3[:, 1] != L3[:, 2]) & (L3[:, 0] != L3[:, 2])
    return _mesh(X[rep], L3[keep], f"{mesh.name}-remesh")


def make_variant(part: Mesh, variant: str, remesh: RemeshConfig = RemeshConfig()) -> Mesh:
    """The mesh of ``variant`` (one of :data:`VARIANTS`) of the partial shape."""
    if variant == "original":
        return part
    if variant.startswith("decimate_"):
        return decimate_to(part, max(int(round(part.n_verts * float(variant.split("_")[1]))), 4),
                           name=f"{part.name}-{variant}")
    if variant == "subdivide":
        return subdivide(part)
    if variant == "remesh":
        return isotropic_remesh(part, part.n_verts, remesh)
    raise ValueError(f"unknown variant {variant!r} (use {', '.join(VARIANTS)})")


def transfer_correspondence(part: Mesh, corr: Correspondence, variant: Mesh, full: Mesh
                            ) -> tuple[Correspondence, float]:
    """The ground truth of ``variant`` from ``part``'s (``corr``: part -> full, on the
    cleaned meshes). Returns it and the largest distance of a variant vertex to the
    original partial surface (in the pair's units)."""
    tri, w, dist = closest_points(part, variant.vertices)
    corners = part.faces[tri]                                   # (n_var, 3)
    X = corr.points(full.vertices)                              # (n_part, 3), NaN = unmatched
    wm = np.where(corr.matched[corners], w, 0.0)                # weights of the matched corners
    total = wm.sum(1)
    ok = total >= 0.5                                           # most of the point's weight is matched
    Y = np.einsum("nk,nkd->nd", wm[ok] / total[ok, None], np.nan_to_num(X[corners[ok]]))
    tri_f = np.full(variant.n_verts, -1, dtype=np.int64)
    w_f = np.zeros((variant.n_verts, 3))
    if ok.any():
        t, bw, _ = closest_points(full, Y)
        tri_f[ok], w_f[ok] = t, bw
    return Correspondence.from_barycentric(tri_f, w_f, full.faces, full.n_verts), float(dist.max())


def edge_cv(mesh: Mesh) -> float:
    """Coefficient of variation (std / mean) of the edge lengths: 0 for a perfectly isotropic mesh."""
    E = edges(mesh.faces)
    L = np.linalg.norm(mesh.vertices[E[:, 0]] - mesh.vertices[E[:, 1]], axis=1)
    return float(L.std() / L.mean())


# ----------------------------------------------------------------------------- running


def variant_pair(pair, variant: str, remesh: RemeshConfig = RemeshConfig()):
    """``(Pair with the variant as its partial shape, info dict)``."""
    from partialmatch.datasets import Pair
    from partialmatch.metrics import region_scores

    t = time.perf_counter()
    mesh = make_variant(pair.part, variant, remesh)
    if variant == "original":
        vp, max_dist = pair, 0.0
    else:
        corr, max_dist = transfer_correspondence(pair.part, pair.corr, mesh, pair.full)
        vp = Pair(name=pair.name, dataset=pair.dataset, cls=pair.cls, full=pair.full, part=mesh, corr=corr,
                  norm=pair.norm)
    gt_iou = region_scores(vp.gt_region(), pair.gt_region(), pair.full_areas)["iou"]
    info = {"n_part": mesh.n_verts, "vertex_ratio": round(mesh.n_verts / pair.part.n_verts, 4),
            "face_ratio": round(mesh.n_faces / pair.part.n_faces, 4), "edge_cv": round(edge_cv(mesh), 4),
            "area_ratio": round(float(face_areas(mesh.vertices, mesh.faces).sum() / total_area(pair.part)), 4),
            "max_dist_to_original": float(f"{max_dist:.3g}"), "gt_iou": round(gt_iou, 4),
            "matched": int(vp.corr.matched.sum()), "make_s": round(time.perf_counter() - t, 2)}
    return vp, info


@dataclass
class Matchers:
    """One matcher per feature extractor, built on first use, all with the same settings
    (``all_anchors``: neither the geometric-consistency filter nor the spreading of the
    anchors, the pipeline before both existed). The shapes are matched as given
    (``max_verts=None``): the benchmark measures the method's own response to the
    discretisation, and its subdivided parts (up to 35,000 vertices) would otherwise be
    decimated back (``DEFAULT_MAX_VERTS``, stop 35; every run before it matched them so)."""

    device: str = "cpu"
    all_anchors: bool = False
    region_scale: float | tuple[float, float] = DEFAULT_REGION_SCALE
    orientation: str = "gated"     # --orientation-search (matching.orientation_option)

    def __post_init__(self):
        self._made: dict = {}

    def get(self, features: str, checkpoint: str | None) -> dict:
        """``{"net": matcher or None, "wks": matcher or None}`` as :func:`partialmatch.bench.run_pair` takes."""
        from partialmatch.anchors import ConsistencyConfig, SpreadConfig
        from partialmatch.matching import NetworkFeatures, PartialMatcher, WKSFeatures, orientation_option

        key = "wks" if features == "wks" else checkpoint
        if key not in self._made:
            extractor = WKSFeatures() if features == "wks" else NetworkFeatures(checkpoint, device=self.device)
            # --all-anchors: the pipeline before the filter and spreading (docs/robustness.md measured it)
            self._made[key] = PartialMatcher(extractor, device=self.device,
                                             consistency=None if self.all_anchors else ConsistencyConfig(),
                                             spread=None if self.all_anchors else SpreadConfig(),
                                             region_scale=self.region_scale,
                                             orientation=orientation_option(self.orientation), max_verts=None)
        return {"wks": self._made[key], "net": None} if features == "wks" else {"net": self._made[key], "wks": None}


def run_variants(pair, variants: tuple[str, ...], features: str, checkpoint: str | None,
                 geodesic_samples: int, matchers: Matchers) -> dict:
    """Every variant of one pair through the matcher: one row ``{name, checkpoint, variants: {v: scores}}``."""
    from partialmatch.bench import BenchConfig, run_pair

    method = "wks+lbo" if features == "wks" else "lbo"
    config = BenchConfig(methods=(method,), device=matchers.device, geodesic_samples=geodesic_samples)
    pair_matchers = matchers.get(features, checkpoint)
    row = {"name": pair.name, "checkpoint": Path(checkpoint).name if checkpoint else None, "variants": {}}
    for v in variants:
        vp, info = variant_pair(pair, v)
        s = run_pair(vp, pair_matchers, config)["methods"][method]
        row["variants"][v] = {**info, **{k: s[k] for k in ("iou", "precision", "recall", "seconds", "anchors")},
                              **({"geodesic_error": s["geodesic_error"]} if "geodesic_error" in s else {}),
                              **({"notes": s["notes"]} if s.get("notes") else {})}
    return row


def summarise(rows: list[dict], variants: tuple[str, ...]) -> dict:
    """Per-variant means and the drop against the original (mean and worst pair)."""
    out = {}
    for v in variants:
        vals = [r["variants"][v] for r in rows if v in r["variants"]]
        if not vals:
            continue
        keys = ["iou", "precision", "recall", "seconds", "vertex_ratio", "edge_cv", "gt_iou"]
        if all("geodesic_error" in x for x in vals):
            keys.append("geodesic_error")
        m = {k: round(float(np.mean([x[k] for x in vals])), 4) for k in keys}
        drops = [r["variants"]["original"]["iou"] - r["variants"][v]["iou"] for r in rows
                 if v in r["variants"] and "original" in r["variants"]]
        if drops and v != "original":
            m["iou_drop"] = round(float(np.mean(drops)), 4)
            m["iou_drop_worst_pair"] = round(float(np.max(drops)), 4)
            m["aim_met"] = bool(m["iou_drop"] <= AIM_DROP)
        m["n_pairs"] = len(vals)
        out[v] = m
    return out


def format_table(summary: dict, n_pairs: int, features: str) -> str:
    lines = [f"SHREC'16 CUTS, {n_pairs} pairs, features {features} (area-weighted IoU on the full shape)",
             f"{'variant':<15} {'verts x':>8} {'edge cv':>8} {'GT IoU':>7} {'IoU':>7} {'drop':>7} {'worst':>7} "
             f"{'prec.':>7} {'recall':>7} {'s/pair':>7}"]
    for v, m in summary.items():
        drop = f"{m['iou_drop']:>7.3f} {m['iou_drop_worst_pair']:>7.3f}" if "iou_drop" in m else f"{'':>7} {'':>7}"
        lines.append(f"{v:<15} {m['vertex_ratio']:>8.2f} {m['edge_cv']:>8.3f} {m['gt_iou']:>7.3f} {m['iou']:>7.3f} "
                     f"{drop} {m['precision']:>7.3f} {m['recall']:>7.3f} {m['seconds']:>7.2f}")
    return "\n".join(lines)


def run_pfarm(features: str, checkpoint: str | None, data_dir, limit: int | None,
              geodesic_samples: int, matchers: Matchers, progress: bool) -> dict:
    """The original PFARM pairs with the same features: per-pair IoU and the mean."""
    from tqdm import tqdm

    from partialmatch.bench import checkpoint_for_pair
    from partialmatch.datasets import list_pairs, load_pairs

    names = list_pairs("pfarm", data_dir)[:limit]
    rows = []
    for pair in tqdm(load_pairs("pfarm", data_dir, names=names), total=len(names), desc="pfarm",
                     disable=not progress, file=sys.stderr):
        ckpt = None if features == "wks" else checkpoint_for_pair("pfarm", pair.name, checkpoint, None)
        rows.append(run_variants(pair, ("original",), features, ckpt, geodesic_samples, matchers))
    ious = [r["variants"]["original"]["iou"] for r in rows]
    return {"n_pairs": len(rows), "iou": round(float(np.mean(ious)), 4) if ious else None,
            "pairs": [{"name": r["name"], "n_part": r["variants"]["original"]["n_part"],
                       "iou": r["variants"]["original"]["iou"]} for r in rows]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--limit", type=int, default=None, help="the first N CUTS pairs in the fixed order (default all 120)")
    p.add_argument("--stride", type=int, default=1,
                   help="every STRIDE-th CUTS pair in the fixed order, after --offset and before --limit "
                        "(5: 24 pairs, shapes 1, 6 and 11 of each class)")
    p.add_argument("--offset", type=int, default=0,
                   help="skip the first N pairs (before --limit): to split a run over processes, whose resume "
                        "files then join into one")
    p.add_argument("--features", choices=["network", "wks"], default="network")
    p.add_argument("--checkpoint", default=None,
                   help="one checkpoint for every pair (default: the fold checkpoint that did not train on the pair)")
    p.add_argument("--variants", default=",".join(VARIANTS), help=f"comma list of {', '.join(VARIANTS)}")
    p.add_argument("--pfarm", action="store_true", help="also the mean IoU of the PFARM pairs (original meshes)")
    p.add_argument("--geodesic-samples", type=int, default=0,
                   help="partial vertices per pair whose map error is measured (default 0: none)")
    p.add_argument("--data-dir", default=None)
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", default=None, help="write settings, per-pair rows and the summary here")
    p.add_argument("--no-resume", action="store_true", help="recompute pairs finished by an earlier run")
    p.add_argument("--all-anchors", action="store_true",
                   help="keep every anchor, neither filtered nor spread (the pipeline before both existed)")
    p.add_argument("--region-scale", default=None, metavar="S|LOW,HIGH",
                   help="the region's area / the part's, as `match --region-scale` (default the matcher's; "
                        "1: the runs made before that setting existed)")
    p.add_argument("--orientation-search", default="gated", choices=("gated", "always", "off"),
                   help="as `match --orientation-search` (default gated, the matcher's; off: the runs made before "
                        "the gate existed)")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)

    import torch
    from tqdm import tqdm

    from partialmatch.anchors import SpreadConfig
    from partialmatch.bench import append_row, checkpoint_for_pair, drop_stale, finished_rows, run_settings, weights_id
    from partialmatch.datasets import list_pairs, load_pairs
    from partialmatch.errors import PartialMatchError
    from partialmatch.io import atomic_path
    from partialmatch.matching import DEFAULT_REPOSE, orientation_option
    from partialmatch.training import default_split_path, read_split

    torch.set_num_threads(args.threads)
    variants = tuple(v.strip() for v in args.variants.split(",") if v.strip())
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        print(f"error: unknown variant(s) {', '.join(bad)} (use {', '.join(VARIANTS)})", file=sys.stderr)
        return 2
    if "original" not in variants:
        variants = ("original",) + variants
    args.region_scale = region_scale_option(args.region_scale)
    settings = run_settings(features=args.features, checkpoint=args.checkpoint, variants=list(variants),
                            geodesic_samples=args.geodesic_samples, remesh=RemeshConfig(),
                            anchor_filter="none" if args.all_anchors else "consistency, spread",
                            spread=None if args.all_anchors else SpreadConfig(), region_scale=args.region_scale,
                            orientation=orientation_option(args.orientation_search), repose=DEFAULT_REPOSE)
    t0, cpu0 = time.perf_counter(), time.process_time()
    try:
        names = list_pairs("shrec16-cuts", args.data_dir)[max(args.offset, 0)::max(args.stride, 1)]
        names = names[:args.limit]
        split = read_split(default_split_path()) if default_split_path().exists() else None
        partial, done = finished_rows(args.json, not args.no_resume, lambda s: print(s, file=sys.stderr), settings)

        def checkpoint_of(name: str) -> str | None:
            return None if args.features == "wks" else checkpoint_for_pair("shrec16-cuts", name, args.checkpoint, split)

        ids: dict[str, str] = {}
        drop_stale(done, checkpoint_of, partial, lambda s: print(s, file=sys.stderr), ids)
        todo = [n for n in names if n not in done]
        matchers = Matchers(args.device, args.all_anchors, args.region_scale, args.orientation_search)
        bar = tqdm(total=len(todo), desc="discretisation", unit="pair", disable=args.quiet, file=sys.stderr)
        for pair in load_pairs("shrec16-cuts", args.data_dir, names=todo) if todo else []:
            ckpt = checkpoint_of(pair.name)
            row = run_variants(pair, variants, args.features, ckpt, args.geodesic_samples, matchers)
            row["weights"] = weights_id(ckpt, ids) if ckpt else None
            done[pair.name] = row
            append_row(partial, row, settings)
            bar.update(1)
            bar.set_postfix({v[:6]: f"{row['variants'][v]['iou']:.2f}" for v in variants})
        bar.close()
        rows = [done[n] for n in names]
        summary = summarise(rows, variants)
        result = {"command": "python benchmarks/discretisation.py " + " ".join(argv if argv is not None
                                                                               else sys.argv[1:]),
                  "dataset": "shrec16-cuts", "n_pairs": len(rows), "settings": settings,
                  "aim": {"max_iou_drop": AIM_DROP, "max_pfarm_gap": AIM_PFARM_GAP}, "variants": summary}
        print(format_table(summary, len(rows), args.features))
        if args.pfarm:
            pf = run_pfarm(args.features, args.checkpoint, args.data_dir, None,
                           args.geodesic_samples, matchers, not args.quiet)
            cuts = summary["original"]["iou"]
            pf["cuts_iou"] = cuts
            pf["gap"] = round(cuts - pf["iou"], 4) if pf["iou"] is not None else None
            pf["aim_met"] = bool(pf["gap"] is not None and abs(pf["gap"]) <= AIM_PFARM_GAP)
            result["pfarm"] = pf
            print(f"PFARM: {pf['n_pairs']} pairs, mean IoU {pf['iou']:.3f} (CUTS original {cuts:.3f}, "
                  f"gap {pf['gap']:+.3f}; aim |gap| <= {AIM_PFARM_GAP})")
        result["wall_s"] = round(time.perf_counter() - t0, 1)
        result["cpu_s"] = round(time.process_time() - cpu0, 1)
        result["pairs"] = rows
        if args.json:
            with atomic_path(args.json) as tmp:
                Path(tmp).write_text(json.dumps(result, indent=1))
            print(f"wrote {args.json}")
    except PartialMatchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    from partialmatch.errors import run_script

    run_script(main)
