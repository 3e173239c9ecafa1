"""Small meshes the code builds itself: for unit tests, the demo and examples.

All functions are deterministic given their arguments (and ``seed`` where random).
"""

from __future__ import annotations

import numpy as np

from partialmatch.mesh import Mesh, clean


def icosphere(subdivisions: int = 4, radius: float = 1.0) -> Mesh:
    """A unit (or ``radius``) icosphere; 10·4^s + 2 vertices."""
    import trimesh

    tm = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return Mesh(np.asarray(tm.vertices), np.asarray(tm.faces), name=f"icosphere{subdivisions}")


def grid(n: int = 30, size: float = 1.0) -> Mesh:
    """A ``size`` × ``size`` square in the z = 0 plane, ``(n+1)²`` vertices, with
    alternating diagonals (so the cotangent Laplacian has no directional bias)."""
    xs = np.linspace(0.0, size, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    faces = []
    for i in range(n):
        for j in range(n):
            a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
            if (i + j) % 2 == 0:
                faces += [(a, b, c), (a, c, d)]
            else:
                faces += [(a, b, d), (b, c, d)]
    return Mesh(V, np.array(faces), name=f"grid{n}")


def submesh(mesh: Mesh, keep_vertices: np.ndarray, name: str | None = None) -> Mesh:
    """The faces all of whose vertices are in the boolean mask ``keep_vertices``
    ``(n_verts,)``, with unused vertices dropped; ``vertex_map`` gives each kept
    vertex's index in ``mesh``."""
    keep = np.asarray(keep_vertices, dtype=bool)
    faces = mesh.faces[keep[mesh.faces].all(axis=1)]
    out = clean(mesh.vertices, faces, name=name or f"{mesh.name}-part", warn=False)
    vmap = out.vertex_map if out.vertex_map is not None else np.arange(out.n_verts)
    return Mesh(out.vertices, out.faces, out.name, vmap, mesh.n_verts, out.problems)


def merge(*meshes: Mesh, name: str = "merged") -> Mesh:
    """Disjoint union of meshes (several connected components)."""
    V, F, off = [], [], 0
    for m in meshes:
        V.append(m.vertices)
        F.append(m.faces + off)
        off += m.n_verts
    return Mesh(np.concatenate(V), np.concatenate(F), name=name)


def bend(mesh: Mesh, angle: float, axis: int = 0) -> Mesh:
    """Bend ``mesh`` around the z axis by up to ``angle`` radians along coordinate
    ``axis``: a near-isometric, non-rigid deformation for tests."""
    V = mesh.vertices.copy()
    t = V[:, axis]
    t = (t - t.min()) / max(float(np.ptp(t)), 1e-12)
    theta = angle * (t - 0.5)
    x, y = V[:, 0].copy(), V[:, 1].copy()
    V[:, 0] = np.cos(theta) * x - np.sin(theta) * y
    V[:, 1] = np.sin(theta) * x + np.cos(theta) * y
    return mesh.with_vertices(V)


def random_rotation(seed: int) -> np.ndarray:
    """A uniformly random rotation matrix ``(3, 3)``."""
    rng = np.random.default_rng(seed)
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


# ----------------------------------------------------------------------------- articulated shapes (demo)

#: limb directions, lengths and widths of :func:`articulated`: all different, so no
#: two limbs are intrinsically alike (a symmetric shape would make partial matching
#: ambiguous for any intrinsic method)
_LIMBS = (
    ((1.0, 0.0, 0.0), 0.9, 0.05),
    ((-1.0, 0.1, 0.0), 1.5, 0.07),
    ((0.0, 1.0, 0.1), 2.2, 0.06),
    ((0.1, -1.0, 0.0), 1.2, 0.09),
    ((0.0, 0.0, 1.0), 1.8, 0.05),
    ((0.6, 0.6, -0.5), 2.6, 0.08),
)


def articulated(subdivisions: int = 5) -> tuple[Mesh, np.ndarray]:
    """A star-shaped body with six limbs of different lengths and widths.

    Returns the mesh (an icosphere pushed out along the limb directions) and the
    skinning weights ``(n_verts, 6)`` of each vertex to each limb (used by
    :func:`repose`).
    """
    m = icosphere(subdivisions)
    x = m.vertices
    dirs = np.array([d for d, _, _ in _LIMBS], dtype=float)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    length = np.array([a for _, a, _ in _LIMBS])
    width = np.array([w for _, _, w in _LIMBS])
    w = np.exp(-(1.0 - x @ dirs.T) / width)
    r = 1.0 + (length * w).sum(1)
    return Mesh(x * r[:, None], m.faces, name="articulated"), w


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def repose(mesh: Mesh, weights: np.ndarray, seed: int, max_angle: float = 0.6) -> Mesh:
    """A new pose of an :func:`articulated` shape: each limb swung about the body's
    centre by a random angle up to ``max_angle`` radians, blended by the skinning
    weights (near-isometric away from the limb roots). Same vertices and faces."""
    rng = np.random.default_rng(seed)
    V = mesh.vertices
    out = V.copy()
    for l in range(weights.shape[1]):
        d = V[np.argmax(weights[:, l])]
        axis = np.cross(d, rng.standard_normal(3))
        R = _rotation(axis, rng.uniform(0.3, 1.0) * max_angle)
        s = np.clip(3.0 * weights[:, l], 0.0, 1.0)[:, None]
        out = out + s * (V @ R.T - V)
    return mesh.with_vertices(out)


def plane_cut(mesh: Mesh, normal, offset: float) -> np.ndarray:
    """Mask ``(n_verts,)`` of vertices with ``normal · x < offset``."""
    n = np.asarray(normal, float)
    return mesh.vertices @ (n / np.linalg.norm(n)) < offset
