"""A synthetic data set the code builds itself: cuts of re-posed articulated shapes.

``"synthetic"``: the full shape is :func:`partialmatch.synthetic.articulated` in its
rest pose; each partial shape is a plane cut of a re-posed copy
(:func:`partialmatch.synthetic.repose`), keeping a seeded random 30–80% of the area.
The ground truth is exact (the part's vertices are the full shape's). It needs no
files, so it serves the demo, its model's training (``partialmatch train --dataset
synthetic``) and tests. Names: ``articulated_pose<P>_cut<C>``; 40 poses × 2 cuts,
poses 1–40 (the demo uses pose 0, which no training pair uses).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import numpy as np

from partialmatch.correspondence import Correspondence
from partialmatch.mesh import Mesh, normalize_pair, vertex_areas

N_POSES = 40
N_CUTS = 2
SUBDIVISIONS = 5


def resolve_data_dir(dataset: str, data_dir) -> Path:
    return Path(".")  # nothing to read


def list_pairs(dataset: str, folder: Path) -> list[str]:
    return [f"articulated_pose{p}_cut{c}" for p in range(1, N_POSES + 1) for c in range(N_CUTS)]


def _parse(name: str) -> tuple[int, int]:
    a, b = name.removeprefix("articulated_pose").split("_cut")
    return int(a), int(b)


def make_pair(pose: int, cut: int, subdivisions: int = SUBDIVISIONS) -> tuple[Mesh, Mesh, np.ndarray]:
    """``(full, part, gt)``: rest-pose full shape, a cut of pose ``pose``, and the
    ground-truth region ``(n_full,)`` bool. Deterministic in ``(pose, cut)``."""
    from partialmatch.synthetic import articulated, repose, submesh

    full, weights = articulated(subdivisions)
    posed = repose(full, weights, seed=pose)
    rng = np.random.default_rng([pose, cut, 7])
    normal = rng.standard_normal(3)
    normal /= np.linalg.norm(normal)
    proj = posed.vertices @ normal
    areas = vertex_areas(posed.vertices, posed.faces)
    order = np.argsort(proj)
    frac = rng.uniform(0.3, 0.8)
    k = int(np.searchsorted(np.cumsum(areas[order]) / areas.sum(), frac))
    keep = np.zeros(full.n_verts, dtype=bool)
    keep[order[: k + 1]] = True
    part = submesh(posed, keep, name=f"articulated_pose{pose}_cut{cut}")
    gt = np.zeros(full.n_verts, dtype=bool)
    gt[part.vertex_map] = True
    part = Mesh(part.vertices, part.faces, part.name)  # a fresh mesh, as if read from a file
    return full, part, gt


def iter_pairs(dataset: str, folder: Path, names: list[str], normalize: bool) -> Iterator:
    from partialmatch.datasets import Pair

    for name in names:
        full, part, gt = make_pair(*_parse(name))
        # the part's vertices are the GT region's, in increasing order (submesh keeps order)
        corr = Correspondence.from_vertex_indices(np.flatnonzero(gt), full.n_verts)
        norm = None
        if normalize:
            full, part, norm = normalize_pair(full, part)
        yield Pair(name=name, dataset=dataset, cls="articulated", full=full, part=part, corr=corr, norm=norm)
