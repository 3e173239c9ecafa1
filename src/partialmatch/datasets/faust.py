"""Partial-to-full pairs made from FAUST (remeshed; Bogo et al. 2014, remeshing of
Ren et al. 2018), for training a feature extractor on humans (e.g. for PFARM).

``"faust-cuts"``: pair ``faust_<i>_<j>`` (``i, j`` three-digit shape ids) is a plane
cut of ``shapes/tr_reg_<i>.off`` (a seeded random plane keeping 30–80 % of the
area) against the whole ``shapes/tr_reg_<j>.off``, with ``j = (i + 13) mod 100`` (another
person in another pose). Ground truth: ``corres/tr_reg_<i>.vts`` row ``r`` ↔
``corres/tr_reg_<j>.vts`` row ``r`` (1-based vertex indices, 5000 rows each); a
vertex that no row names takes the target of the nearest vertex that one names
(within two mean edge lengths; else no match). 100 pairs, ids 0–99 in order.
Registered as ``"faust-cuts"`` in :data:`partialmatch.datasets.DATASETS`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import numpy as np

from partialmatch.errors import DatasetError

N_SHAPES = 100
OFFSET = 13
UP_AXIS = 1                   # FAUST humans stand along y (SHREC'16: z)
SHAPES_PER_PERSON = 10        # tr_reg_<10 p + q>: person p in pose q
#: the first 40 pairs (shapes 0–52, persons 0–5) are the validation pairs on which the
#: CUTS models and the pipeline's settings are chosen (``bench faust-cuts --limit 40``)
VALIDATION_PAIRS = 40
#: FAUST shapes that PFARM's partial scans are cuts of (``cut-1--19-tr-scan-094``)
PFARM_SHAPES = frozenset({94})


def resolve_data_dir(dataset: str, data_dir) -> Path:
    from partialmatch.datasets import _find_layout

    return _find_layout(dataset, data_dir, "faust", ("shapes", "corres"))


def list_pairs(dataset: str, folder: Path) -> list[str]:
    names = [f"faust_{i:03d}_{(i + OFFSET) % N_SHAPES:03d}" for i in range(N_SHAPES)]
    return [n for n in names if (folder / "shapes" / f"tr_reg_{n[6:9]}.off").exists()]


def shape_ids(name: str) -> tuple[int, int]:
    """``faust_<iii>_<jjj>`` -> ``(i, j)``: the cut shape's id and the full shape's."""
    try:
        return int(name[6:9]), int(name[10:13])
    except ValueError:
        raise DatasetError(f"not a faust-cuts pair name: {name!r} (expected faust_<iii>_<jjj>)") from None


def training_names(names: list[str]) -> list[str]:
    """Of ``names`` (:func:`list_pairs`, in its order), the pairs that may be added to
    another data set's training (``train --extra faust-cuts``) without touching a
    validation or benchmark shape: no shape of a person that a validation pair (the
    first :data:`VALIDATION_PAIRS`) shows, and no shape that a PFARM scan was cut from.
    Of the 100 pairs, 26 (``faust_060_073`` … ``faust_086_099`` without
    ``faust_081_094``: persons 6–9)."""
    val_persons = {s // SHAPES_PER_PERSON for n in names[:VALIDATION_PAIRS] for s in shape_ids(n)}
    out = []
    for n in names:
        ids = set(shape_ids(n))
        if not {s // SHAPES_PER_PERSON for s in ids} & val_persons and not ids & PFARM_SHAPES:
            out.append(n)
    return out


def _read_vts(path: Path) -> np.ndarray:
    if not path.exists():
        raise DatasetError("correspondence file missing", path)
    try:
        return np.loadtxt(path, dtype=np.int64).reshape(-1) - 1
    except ValueError as exc:
        raise DatasetError(f"not a .vts file ({exc})", path) from None


def plane_cut_mask(vertices: np.ndarray, faces: np.ndarray, seed: int, lo: float = 0.3, hi: float = 0.8) -> np.ndarray:
    """``(n,)`` bool: the vertices below a seeded random plane holding a random
    ``lo``–``hi`` fraction of the area."""
    from partialmatch.mesh import vertex_areas

    rng = np.random.default_rng([seed, 11])
    normal = rng.standard_normal(3)
    normal /= np.linalg.norm(normal)
    order = np.argsort(vertices @ normal)
    areas = vertex_areas(vertices, faces)
    k = int(np.searchsorted(np.cumsum(areas[order]) / areas.sum(), rng.uniform(lo, hi)))
    keep = np.zeros(len(vertices), dtype=bool)
    keep[order[: k + 1]] = True
    return keep


def _fill_nearest(mesh, to_full: np.ndarray, radius: float = 2.0) -> np.ndarray:
    """Give each vertex without a row the target of the nearest vertex that has one,
    if it lies within ``radius`` mean edge lengths (the .vts rows name only ~60 % of
    the remeshed vertices)."""
    from scipy.spatial import cKDTree

    from partialmatch.mesh import mean_edge_length

    has = np.flatnonzero(to_full >= 0)
    miss = np.flatnonzero(to_full < 0)
    if len(has) == 0 or len(miss) == 0:
        return to_full
    d, k = cKDTree(mesh.vertices[has]).query(mesh.vertices[miss])
    out = to_full.copy()
    close = d <= radius * mean_edge_length(mesh)
    out[miss[close]] = to_full[has[k[close]]]
    return out


def iter_pairs(dataset: str, folder: Path, names: list[str], normalize: bool) -> Iterator:
    from partialmatch.correspondence import Correspondence
    from partialmatch.datasets import Pair
    from partialmatch.io import read_mesh
    from partialmatch.mesh import Mesh, normalize_pair
    from partialmatch.synthetic import submesh

    for name in names:
        i, j = shape_ids(name)
        src = read_mesh(folder / "shapes" / f"tr_reg_{i:03d}.off", warn=False)
        full = read_mesh(folder / "shapes" / f"tr_reg_{j:03d}.off", warn=False)
        vi = _read_vts(folder / "corres" / f"tr_reg_{i:03d}.vts")
        vj = _read_vts(folder / "corres" / f"tr_reg_{j:03d}.vts")
        if len(vi) != len(vj):
            raise DatasetError(f"tr_reg_{i:03d}.vts and tr_reg_{j:03d}.vts differ in length", folder / "corres")
        # original vertex ids -> cleaned ids on both shapes
        inv_src, inv_full = src.original_to_current(), full.original_to_current()
        ok = (vi >= 0) & (vi < len(inv_src)) & (vj >= 0) & (vj < len(inv_full))
        a, b = inv_src[vi[ok]], inv_full[vj[ok]]
        good = (a >= 0) & (b >= 0)
        to_full = np.full(src.n_verts, -1, dtype=np.int64)
        to_full[a[good][::-1]] = b[good][::-1]  # first row wins
        to_full = _fill_nearest(src, to_full)
        part = submesh(src, plane_cut_mask(src.vertices, src.faces, seed=i), name=name)
        corr = Correspondence.from_vertex_indices(to_full[part.vertex_map], full.n_verts)
        part = Mesh(part.vertices, part.faces, part.name)
        norm = None
        if normalize:
            full, part, norm = normalize_pair(full, part)
        yield Pair(name=name, dataset=dataset, cls="human", full=full, part=part, corr=corr, norm=norm)
