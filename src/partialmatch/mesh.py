"""Triangle meshes as plain arrays: the :class:`Mesh` type, validation, cleaning,
topology queries and pair normalisation.

Nothing here reads files (see :mod:`partialmatch.io`) or builds operators (see
:mod:`partialmatch.geometry`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from partialmatch.errors import MeshError


class MeshWarning(UserWarning):
    """A mesh that works but is unusual (non-manifold edges, several components)."""


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh.

    Attributes:
        vertices: ``(n_verts, 3)`` float64 coordinates.
        faces: ``(n_faces, 3)`` int64 vertex indices.
        name: a label (usually the file stem).
        vertex_map: ``(n_verts,)`` index of each vertex in the original input, or
            ``None`` when the vertices are the input's own. Results computed on this
            mesh can be reported on the original vertices with :meth:`to_original`.
        n_original_vertices: number of vertices of the original input.
        problems: problems found and repaired while loading, one string each.
        original_faces: the faces as read, in the original vertex numbering (kept so
            that files indexing the original triangles, e.g. SHREC'16 ``.baryc_gt``,
            can be resolved after cleaning); ``None`` when nothing was removed.
    """

    vertices: np.ndarray
    faces: np.ndarray
    name: str = ""
    vertex_map: np.ndarray | None = None
    n_original_vertices: int | None = None
    problems: tuple[str, ...] = field(default_factory=tuple)
    original_faces: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", np.ascontiguousarray(self.vertices, dtype=np.float64))
        object.__setattr__(self, "faces", np.ascontiguousarray(self.faces, dtype=np.int64))
        if self.n_original_vertices is None:
            object.__setattr__(self, "n_original_vertices", len(self.vertices))

    @property
    def n_verts(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    def with_vertices(self, vertices: np.ndarray) -> "Mesh":
        """The same mesh (same faces, map and name) with new vertex positions."""
        return Mesh(vertices, self.faces, self.name, self.vertex_map, self.n_original_vertices,
                    self.problems, self.original_faces)

    def original_to_current(self) -> np.ndarray:
        """``(n_original_vertices,)`` index of each original vertex in this mesh, -1 if removed."""
        if self.vertex_map is None:
            return np.arange(self.n_verts)
        inv = np.full(self.n_original_vertices, -1, dtype=np.int64)
        inv[self.vertex_map] = np.arange(self.n_verts)
        return inv

    def to_original(self, values: np.ndarray, fill: float | int = 0) -> np.ndarray:
        """Scatter per-vertex ``values`` ``(n_verts, ...)`` back onto the original
        vertices ``(n_original_vertices, ...)``; removed vertices get ``fill``."""
        values = np.asarray(values)
        if self.vertex_map is None:
            return values
        out = np.full((self.n_original_vertices,) + values.shape[1:], fill, dtype=values.dtype)
        out[self.vertex_map] = values
        return out

    def __repr__(self) -> str:
        return f"Mesh(name={self.name!r}, n_verts={self.n_verts}, n_faces={self.n_faces})"


# ----------------------------------------------------------------------------- geometry basics


def face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Triangle areas ``(n_faces,)``."""
    v = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)


def vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Barycentric (lumped) vertex areas ``(n_verts,)``: a third of each adjacent face."""
    a = face_areas(vertices, faces) / 3.0
    return np.bincount(faces.ravel(), weights=np.repeat(a, 3), minlength=len(vertices))


def total_area(mesh: Mesh) -> float:
    return float(face_areas(mesh.vertices, mesh.faces).sum())


def area_centroid(mesh: Mesh) -> np.ndarray:
    """The area-weighted centroid ``(3,)`` (vertex positions weighted by vertex areas)."""
    a = vertex_areas(mesh.vertices, mesh.faces)
    return (a[:, None] * mesh.vertices).sum(0) / a.sum()


#: the names of the signed coordinate axes (:func:`axis_vector`)
AXES = ("x", "y", "z", "-x", "-y", "-z")


def axis_vector(axis: str | int) -> np.ndarray:
    """The unit vector ``(3,)`` of a signed coordinate axis: ``"x"``, ``"y"``, ``"z"``
    (a leading ``+`` allowed), ``"-x"``, ``"-y"``, ``"-z"``, or an index 0, 1, 2."""
    text = str(axis).strip().lower()
    sign = -1.0 if text.startswith("-") else 1.0
    name = text.lstrip("+-")
    index = {"x": 0, "y": 1, "z": 2, "0": 0, "1": 1, "2": 2}.get(name)
    if index is None or text.count("-") + text.count("+") > 1:
        raise ValueError(f"an axis is one of {', '.join(AXES)} (or 0, 1, 2); got {axis!r}")
    v = np.zeros(3)
    v[index] = sign
    return v


def rotation_onto(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The shortest rotation ``(3, 3)`` taking the direction ``a`` ``(3,)`` onto ``b``
    ``(3,)`` (about their cross product; for opposite directions, a half turn about an
    axis perpendicular to ``a``, the first coordinate axis not parallel to it)."""
    a = np.asarray(a, dtype=np.float64) / np.linalg.norm(a)
    b = np.asarray(b, dtype=np.float64) / np.linalg.norm(b)
    c, axis = float(a @ b), np.cross(a, b)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        e = np.eye(3)[int(np.argmin(np.abs(a)))]
        n = np.cross(a, e)
        n /= np.linalg.norm(n)
        return 2.0 * np.outer(n, n) - np.eye(3)
    k = axis / s
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def rotated(mesh: Mesh, R: np.ndarray | None) -> Mesh:
    """``mesh`` rotated by ``R`` ``(3, 3)`` about the origin (``None``: as it is)."""
    return mesh if R is None else mesh.with_vertices(mesh.vertices @ np.asarray(R).T)


def rotated_about_centroid(mesh: Mesh, R: np.ndarray) -> Mesh:
    """``mesh`` rotated by ``R`` ``(3, 3)`` about the mean of its vertices (which stays put)."""
    c = mesh.vertices.mean(axis=0)
    return mesh.with_vertices((mesh.vertices - c) @ np.asarray(R).T + c)


def mean_edge_length(mesh: Mesh) -> float:
    e = edges(mesh.faces)
    return float(np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1).mean())


# ----------------------------------------------------------------------------- topology


def _half_edges(faces: np.ndarray) -> np.ndarray:
    """All ``(3 n_faces, 2)`` directed edges of the faces."""
    return faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)


def edge_counts(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges ``(n_edges, 2)`` (sorted pairs) and how many faces use each."""
    he = np.sort(_half_edges(faces), axis=1)
    if len(he) == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)
    # one int64 key per edge: a 1-D unique is ~10x faster than np.unique(axis=0), same order
    n = int(he.max()) + 1
    keys, counts = np.unique(he[:, 0].astype(np.int64) * n + he[:, 1], return_counts=True)
    return np.stack([keys // n, keys % n], axis=1), counts


def edges(faces: np.ndarray) -> np.ndarray:
    """Undirected edges ``(n_edges, 2)``."""
    return edge_counts(faces)[0]


def boundary_edges(faces: np.ndarray) -> np.ndarray:
    """Edges used by exactly one face ``(n_b, 2)``."""
    e, c = edge_counts(faces)
    return e[c == 1]


def boundary_vertices(mesh: Mesh) -> np.ndarray:
    """Boolean mask ``(n_verts,)`` of vertices on a boundary edge."""
    mask = np.zeros(mesh.n_verts, dtype=bool)
    mask[boundary_edges(mesh.faces).ravel()] = True
    return mask


def n_boundary_loops(mesh: Mesh) -> int:
    """Number of boundary loops (connected components of the boundary-edge graph)."""
    be = boundary_edges(mesh.faces)
    if len(be) == 0:
        return 0
    verts = np.unique(be)
    idx = np.searchsorted(verts, be)
    g = sp.coo_matrix((np.ones(len(be)), (idx[:, 0], idx[:, 1])), shape=(len(verts), len(verts)))
    return int(connected_components(g, directed=False)[0])


def vertex_components(mesh: Mesh) -> tuple[int, np.ndarray]:
    """Connected components through edges: their number and a label per vertex ``(n_verts,)``."""
    e = edges(mesh.faces)
    n = mesh.n_verts
    g = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    k, labels = connected_components(g, directed=False)
    return int(k), labels


def non_manifold_edges(faces: np.ndarray) -> np.ndarray:
    """Edges used by more than two faces ``(n_nm, 2)``."""
    e, c = edge_counts(faces)
    return e[c > 2]


# ----------------------------------------------------------------------------- validation and cleaning


def validate_arrays(vertices: np.ndarray, faces: np.ndarray, path: str | None = None) -> None:
    """Raise :class:`MeshError` naming the problem for arrays that cannot form a mesh."""
    vertices = np.asarray(vertices)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise MeshError(f"vertices must have shape (n, 3), got {vertices.shape}", path)
    if len(vertices) == 0:
        raise MeshError("empty mesh: no vertices", path)
    if faces.ndim != 2 or (faces.size and faces.shape[1] != 3):
        raise MeshError(f"faces must be triangles with shape (m, 3), got {faces.shape}", path)
    if len(faces) == 0:
        raise MeshError("empty mesh: no faces", path)
    if not np.issubdtype(vertices.dtype, np.number):
        raise MeshError("vertex coordinates are not numeric", path)
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise MeshError(f"{int(bad.sum())} vertices have NaN or infinite coordinates (first: vertex {int(np.argmax(bad))})", path)
    big = float(np.abs(vertices).max())
    if big > 1e100:
        raise MeshError(f"coordinates too large (|x| up to {big:.3g}): areas would overflow", path)
    if not np.issubdtype(faces.dtype, np.integer):
        if not np.issubdtype(faces.dtype, np.number) or not np.all(np.isfinite(faces)) or np.any(faces != np.round(faces)):
            raise MeshError("face indices are not integers", path)
    fmin, fmax = int(faces.min()), int(faces.max())
    if fmin < 0:
        raise MeshError(f"negative face index {fmin}", path)
    if fmax >= len(vertices):
        raise MeshError(f"face index {fmax} out of range for {len(vertices)} vertices", path)


def clean(vertices: np.ndarray, faces: np.ndarray, name: str = "", path: str | None = None,
          warn: bool = True) -> Mesh:
    """Validate and repair raw arrays into a :class:`Mesh`.

    Removed (and listed in ``Mesh.problems``): faces with a repeated vertex,
    zero-area faces, duplicate faces (same vertex set), and vertices no face uses.
    ``Mesh.vertex_map`` maps the kept vertices to the input's indices.
    Warned about (kept): non-manifold edges and several connected components.

    Raises:
        MeshError: NaN/inf coordinates, bad face indices, or nothing left.
    """
    validate_arrays(vertices, faces, path)
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces).astype(np.int64)
    faces_in = faces
    n_in = len(vertices)
    problems: list[str] = []

    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    if repeated.any():
        problems.append(f"removed {int(repeated.sum())} faces with a repeated vertex")
        faces = faces[~repeated]
    if len(faces):
        area = face_areas(vertices, faces)
        scale = max(float(np.ptp(vertices, axis=0).max()), 1e-300)
        zero = area <= 1e-14 * scale * scale
        if zero.any():
            problems.append(f"removed {int(zero.sum())} zero-area faces")
            faces = faces[~zero]
    if len(faces):
        sf = np.sort(faces, axis=1)
        n = int(sf.max()) + 1
        if n < 2 ** 20:  # n**3 fits an int64 key: fast 1-D unique (same first occurrences)
            _, first = np.unique((sf[:, 0] * n + sf[:, 1]) * n + sf[:, 2], return_index=True)
        else:
            _, first = np.unique(sf, axis=0, return_index=True)
        if len(first) < len(faces):
            problems.append(f"removed {len(faces) - len(first)} duplicate faces")
            faces = faces[np.sort(first)]
    if len(faces) == 0:
        raise MeshError("no valid faces left after removing degenerate ones", path)

    used = np.zeros(n_in, dtype=bool)
    used[faces.ravel()] = True
    vertex_map = None
    if not used.all():
        problems.append(f"removed {int((~used).sum())} unreferenced vertices")
        vertex_map = np.flatnonzero(used)
        remap = np.full(n_in, -1, dtype=np.int64)
        remap[vertex_map] = np.arange(len(vertex_map))
        vertices = vertices[vertex_map]
        faces = remap[faces]

    mesh = Mesh(vertices, faces, name, vertex_map, n_in, ())
    notes = []
    nm = len(non_manifold_edges(faces))
    if nm:
        notes.append(f"{nm} non-manifold edges")
    k, _ = vertex_components(mesh)
    if k > 1:
        notes.append(f"{k} connected components")
    for note in notes:
        if warn:
            warnings.warn(f"{path or name or 'mesh'}: {note}", MeshWarning, stacklevel=2)
    original = faces_in if (problems or vertex_map is not None) else None
    return Mesh(vertices, faces, name, vertex_map, n_in, tuple(problems + notes), original)


# ----------------------------------------------------------------------------- resolution


def decimate(mesh: Mesh, n_verts: int) -> Mesh:
    """A quadric-decimated copy with about ``n_verts`` vertices (the mesh itself if it
    already has fewer, or if trimesh's decimation backend is not installed)."""
    if mesh.n_verts <= n_verts:
        return mesh
    import trimesh

    # copies: fast-simplification takes only writable arrays, and a mesh's may be read-only
    t = trimesh.Trimesh(np.array(mesh.vertices, dtype=np.float64), np.array(mesh.faces, dtype=np.int64), process=False)
    try:
        d = t.simplify_quadric_decimation(face_count=int(round(mesh.n_faces * n_verts / mesh.n_verts)))
    except (ImportError, ModuleNotFoundError):
        warnings.warn("fast-simplification is not installed; the mesh is used at its full resolution (slower)")
        return mesh
    return clean(np.asarray(d.vertices), np.asarray(d.faces), name=f"{mesh.name}-dec{n_verts}", warn=False)


def decimated_nearest(mesh: Mesh, n_verts: int, min_verts: int = 0) -> tuple[Mesh, np.ndarray] | None:
    """``mesh`` decimated to about ``max(n_verts, min_verts)`` vertices (:func:`decimate`;
    the matchers' ``min_verts``: 4× the eigenpairs they compute) and each of its own
    vertices' nearest decimated vertex ``(mesh.n_verts,)``, by which results on the
    decimated copy are carried back to it; ``None`` where that would not decimate it (it
    has no more vertices than that, or no decimation backend is installed)."""
    n_verts = max(int(n_verts), int(min_verts))
    if n_verts >= mesh.n_verts:
        return None
    from scipy.spatial import cKDTree

    coarse = decimate(mesh, n_verts)
    if coarse is mesh:                      # no decimation backend
        return None
    return coarse, cKDTree(coarse.vertices).query(mesh.vertices)[1].astype(np.int64)


def vertex_density(mesh: Mesh) -> float:
    """Vertices per unit area."""
    return mesh.n_verts / total_area(mesh)


# ----------------------------------------------------------------------------- normalisation


@dataclass(frozen=True)
class PairNormalization:
    """``x_normalised = (x - center) * scale`` for both shapes of a pair.

    ``scale`` makes the full shape's total area 1; ``center`` is the full shape's
    area-weighted centroid. :meth:`invert` maps normalised coordinates back.
    """

    center: np.ndarray
    scale: float

    def apply(self, vertices: np.ndarray) -> np.ndarray:
        return (vertices - self.center) * self.scale

    def invert(self, vertices: np.ndarray) -> np.ndarray:
        return vertices / self.scale + self.center


def normalize_pair(full: Mesh, part: Mesh) -> tuple[Mesh, Mesh, PairNormalization]:
    """Centre and scale both shapes by one factor so that ``full`` has total area 1.

    Returns the two normalised meshes and the transform (so outputs can be mapped back).
    """
    area = total_area(full)
    if not area > 0:
        raise MeshError("full shape has zero area", full.name or None)
    norm = PairNormalization(center=area_centroid(full), scale=1.0 / np.sqrt(area))
    return full.with_vertices(norm.apply(full.vertices)), part.with_vertices(norm.apply(part.vertices)), norm


def normalize_area(mesh: Mesh) -> tuple[Mesh, PairNormalization]:
    """Centre one shape and scale it to unit total area."""
    m, _, norm = normalize_pair(mesh, mesh)
    return m, norm
