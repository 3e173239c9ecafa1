"""Spectral operators on triangle meshes: the cotangent Laplacian, lumped mass and
the Laplace–Beltrami eigenpairs (Neumann or Dirichlet), cached on disk.

Conventions:
    * ``L`` is the positive semi-definite cotangent Laplacian (``L = -Δ`` weak form),
      ``M`` the diagonal lumped (barycentric) mass, both ``(n_verts, n_verts)``.
    * Eigenpairs solve ``L φ = λ M φ`` with ``0 ≤ λ_0 ≤ λ_1 ≤ ...``; the
      eigenvectors are M-orthonormal (``Φᵀ M Φ = I``).
    * Sign convention: each eigenvector is flipped so that its entry of largest
      absolute value is positive (ties: the lowest index). Deterministic for a given
      mesh; not isometry-invariant (no sign convention is).
"""

from __future__ import annotations

import os
import sys
import warnings
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from partialmatch.cache import Cache, default_cache
from partialmatch.errors import MeshError
from partialmatch.mesh import Mesh, boundary_vertices, vertex_areas

Boundary = Literal["neumann", "dirichlet"]
LaplacianKind = Literal["cotan", "robust"]

#: bump when the operators' numbers change, so stale cache entries are not reused
OPERATORS_VERSION = "2"


def laplacian(mesh: Mesh, kind: LaplacianKind = "cotan") -> tuple[sp.csr_matrix, np.ndarray]:
    """Cotangent Laplacian ``L`` ``(n, n)`` (PSD) and lumped vertex areas ``(n,)``.

    ``kind="cotan"``: the plain first-order FEM cotangent scheme (potpourri3d), as in
    the paper (sec. 4.5). ``kind="robust"``: the intrinsic-Delaunay "tufted"
    Laplacian of Sharp & Crane 2020 (robust-laplacian), better on non-manifold or
    badly shaped meshes.
    """
    if kind == "cotan":
        import potpourri3d as pp3d

        L = pp3d.cotan_laplacian(mesh.vertices, mesh.faces)
        mass = vertex_areas(mesh.vertices, mesh.faces)
    elif kind == "robust":
        import robust_laplacian

        L, M = robust_laplacian.mesh_laplacian(mesh.vertices, mesh.faces)
        mass = np.asarray(M.diagonal()).copy()
    else:
        raise ValueError(f"unknown Laplacian kind {kind!r} (use 'cotan' or 'robust')")
    L = sp.csr_matrix(L, dtype=np.float64)
    L = 0.5 * (L + L.T)
    return L.tocsr(), mass


def _fix_signs(evecs: np.ndarray) -> np.ndarray:
    idx = np.argmax(np.abs(evecs), axis=0)
    signs = np.sign(evecs[idx, np.arange(evecs.shape[1])])
    signs[signs == 0] = 1.0
    return evecs * signs


def generalized_eigenpairs(L: sp.spmatrix, mass: np.ndarray, k: int, path: str | None = None
                           ) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` smallest eigenpairs of ``L φ = λ M φ`` with ``M = diag(mass)``.

    Shift-invert Lanczos (``eigsh``, ``sigma`` slightly below 0) first; if that fails
    (singular factorisation, no convergence), retries with a larger shift and a
    mass floor, then falls back to a dense solve for small meshes or LOBPCG.

    Returns:
        evals ``(k,)`` ascending and evecs ``(n, k)`` M-orthonormal, signs fixed.
    """
    n = L.shape[0]
    if k < 1:
        raise ValueError("k must be at least 1")
    if k >= n:
        raise MeshError(f"mesh has {n} vertices, fewer than the {k} + 1 needed for {k} eigenpairs", path)
    mass = np.asarray(mass, dtype=np.float64)
    floor = 1e-8 * float(mass.mean())
    mass = np.maximum(mass, floor)
    M = sp.diags(mass).tocsc()
    L = sp.csc_matrix(L)
    evals = evecs = None
    scale = float(np.abs(L.diagonal()).mean() / mass.mean()) or 1.0
    # a few extra pairs: Lanczos can miss a member of a (near-)multiple eigenvalue at
    # the end of the wanted range (seen on an icosphere: 6 of the 7 l=3 pairs at k=16)
    k_solve = min(k + max(4, k // 16), n - 2)
    for sigma in (-1e-8 * scale, -1e-4 * scale, -1e-2 * scale):
        if n <= 2 * k + 50:
            break
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                # fixed random start vector: deterministic, and not an eigenvector
                # (a constant v0 is one, and then Lanczos can miss multiplicities)
                v0 = np.random.default_rng(0).standard_normal(n)
                evals, evecs = sla.eigsh(L, k=k_solve, M=M, sigma=sigma, which="LM", tol=1e-10, v0=v0)
            if np.all(np.isfinite(evals)) and np.all(np.isfinite(evecs)):
                break
        except (RuntimeError, sla.ArpackError, sla.ArpackNoConvergence, ValueError):
            evals = evecs = None
    if evals is None:
        if n <= 4000:
            evals, evecs = scipy.linalg.eigh(L.toarray(), np.diag(mass), subset_by_index=(0, k - 1))
        else:
            rng = np.random.default_rng(0)
            X = rng.standard_normal((n, k))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                evals, evecs = sla.lobpcg(L + 1e-8 * scale * M, X, B=M, largest=False, tol=1e-8, maxiter=2000)
            evals = evals - 1e-8 * scale
    order = np.argsort(evals)[:k]
    evals, evecs = evals[order], evecs[:, order]
    # re-orthonormalise w.r.t. M (eigsh's vectors are M-orthonormal up to tolerance;
    # within a multiplicity cluster this makes it exact)
    G = evecs.T @ (mass[:, None] * evecs)
    Lc = np.linalg.cholesky(0.5 * (G + G.T))
    evecs = np.linalg.solve(Lc, evecs.T).T
    evals = np.maximum(evals, 0.0) if evals[0] > -1e-9 * scale else evals
    return evals, _fix_signs(evecs)


@dataclass(frozen=True, eq=False)
class Operators:
    """Spectral operators of one mesh.

    Attributes:
        mass: ``(n_verts,)`` lumped vertex areas.
        L: ``(n_verts, n_verts)`` sparse PSD cotangent Laplacian.
        evals: ``(k,)`` eigenvalues, ascending.
        evecs: ``(n_verts, k)`` M-orthonormal eigenvectors (zero on the boundary for
            ``boundary="dirichlet"``).
        boundary: ``"neumann"`` or ``"dirichlet"``.
    """

    mass: np.ndarray
    L: sp.csr_matrix
    evals: np.ndarray
    evecs: np.ndarray
    boundary: str = "neumann"

    @property
    def k(self) -> int:
        return int(self.evals.shape[0])

    def truncated(self, k: int) -> "Operators":
        """The first ``k`` eigenpairs (``k`` ≤ the stored number)."""
        if k > self.k:
            raise ValueError(f"asked for {k} eigenpairs, only {self.k} computed")
        return Operators(self.mass, self.L, self.evals[:k], self.evecs[:, :k], self.boundary)


def low_pass(values: np.ndarray, evecs: np.ndarray, mass: np.ndarray, k: int,
             weights: np.ndarray | None = None) -> np.ndarray:
    """``values (n_verts, d)`` projected onto the first ``k`` eigenvectors ``evecs (n_verts,
    ≥k)``: the mass-weighted least-squares fit ``Φ c`` over the vertices with nonzero
    ``weights (n_verts,)`` (default all, for which it is ``Φ Φᵀ M values``). Vertices of
    weight zero take the fit of their neighbours. ``(n_verts, d)``. (Training's
    ``blend_pose`` does the same fit in torch, in the input's precision, as the shipped
    ``cuts-poses`` checkpoints were trained with it.)"""
    phi = np.asarray(evecs[:, :k], dtype=np.float64)
    w = np.asarray(mass, dtype=np.float64).reshape(-1)
    if weights is not None:
        w = w * np.asarray(weights, dtype=np.float64)
    gram = phi.T @ (w[:, None] * phi)               # (k, k); the identity when every weight is 1
    gram += 1e-8 * np.trace(gram) * np.eye(len(gram))
    return phi @ np.linalg.solve(gram, phi.T @ (w[:, None] * np.asarray(values, dtype=np.float64)))


def compute_operators(mesh: Mesh, k: int = 128, boundary: Boundary = "neumann",
                      laplacian_kind: LaplacianKind = "cotan") -> Operators:
    """Laplacian, mass and the first ``k`` eigenpairs of ``mesh`` (no cache).

    ``boundary="dirichlet"`` solves the eigenproblem on the interior vertices with
    φ = 0 on boundary vertices (paper eq. 2); a closed mesh has no boundary and gets
    the Neumann basis.
    """
    if boundary not in ("neumann", "dirichlet"):
        raise ValueError(f"unknown boundary condition {boundary!r} (use 'neumann' or 'dirichlet')")
    L, mass = laplacian(mesh, laplacian_kind)
    if boundary == "dirichlet":
        bmask = boundary_vertices(mesh)
        interior = np.flatnonzero(~bmask)
        if len(interior) <= k:
            raise MeshError(f"mesh has {len(interior)} interior vertices, too few for {k} Dirichlet eigenpairs",
                            mesh.name or None)
        Li = L[interior][:, interior]
        evals, ev_i = generalized_eigenpairs(Li, mass[interior], k, mesh.name or None)
        evecs = np.zeros((mesh.n_verts, k))
        evecs[interior] = ev_i
    else:
        evals, evecs = generalized_eigenpairs(L, mass, k, mesh.name or None)
    return Operators(mass=mass, L=L, evals=evals, evecs=evecs, boundary=boundary)


def get_operators(mesh: Mesh, k: int = 128, boundary: Boundary = "neumann",
                  laplacian_kind: LaplacianKind = "cotan", cache: Cache | None | bool = True) -> Operators:
    """:func:`compute_operators` through the disk cache.

    ``cache=True`` uses :func:`partialmatch.cache.default_cache` (the
    ``PARTIALMATCH_CACHE`` folder, ``~/.cache/partialmatch`` by default; set it to
    an empty string to disable), ``False``/``None`` computes without caching, or pass
    a :class:`Cache`. Entries are keyed by the vertex and face bytes, ``k``, the
    boundary condition, the Laplacian kind and :data:`OPERATORS_VERSION`.
    """
    if cache is True:
        cache = default_cache()
    if not cache:
        return compute_operators(mesh, k, boundary, laplacian_kind)
    key = cache.key("operators", OPERATORS_VERSION, mesh.vertices, mesh.faces,
                    k=k, boundary=boundary, laplacian=laplacian_kind)
    entry = cache.load(key)
    if entry is not None:
        try:
            n = mesh.n_verts
            L = sp.csr_matrix((entry["L_data"], entry["L_indices"], entry["L_indptr"]), shape=(n, n))
            ops = Operators(entry["mass"], L, entry["evals"], entry["evecs"], boundary)
            if ops.evecs.shape == (n, k) and ops.mass.shape == (n,):
                return ops
        except (KeyError, ValueError):
            pass
    ops = compute_operators(mesh, k, boundary, laplacian_kind)
    cache.save(key, mass=ops.mass, evals=ops.evals, evecs=ops.evecs,
               L_data=ops.L.data, L_indices=ops.L.indices, L_indptr=ops.L.indptr)
    return ops


# ----------------------------------------------------------------------------- spatial gradients
# (appended for DiffusionNet, partialmatch.layers; Sharp et al., ACM ToG 2022, sec. 3.3)

GRADIENT_VERSION = "1"


@dataclass(frozen=True, eq=False)
class GradientOperators:
    """Per-vertex tangent frames and the sparse gradient in those frames.

    Attributes:
        frames: ``(n_verts, 3, 3)``; ``frames[i] = (x_i, y_i, n_i)`` rows: two tangent
            axes and the unit normal of vertex ``i``.
        grad_x, grad_y: ``(n_verts, n_verts)`` sparse; for a scalar function ``f``
            ``(n_verts,)``, ``grad_x @ f + 1j * grad_y @ f`` is its gradient at each
            vertex as a complex number in the frame ``(x_i, y_i)``.
    """

    frames: np.ndarray
    grad_x: sp.csr_matrix
    grad_y: sp.csr_matrix


def vertex_normals(mesh: Mesh) -> np.ndarray:
    """Area-weighted unit vertex normals ``(n_verts, 3)`` (isolated vertices: +z)."""
    v, f = mesh.vertices, mesh.faces
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length = 2 area
    n = np.zeros_like(v)
    for c in range(3):
        np.add.at(n, f[:, c], fn)
    norm = np.linalg.norm(n, axis=1)
    bad = norm < 1e-12 * max(float(norm.max()), 1e-300)
    n[bad] = (0.0, 0.0, 1.0)
    norm[bad] = 1.0
    return n / norm[:, None]


def tangent_frames(mesh: Mesh) -> np.ndarray:
    """Orthonormal per-vertex frames ``(n_verts, 3, 3)``: rows ``x, y, normal``.

    ``x`` is the projection of the first edge leaving the vertex onto the tangent
    plane (any choice works: DiffusionNet's gradient features are invariant to the
    frame's rotation); ``y = n × x``.
    """
    n = vertex_normals(mesh)
    v, f = mesh.vertices, mesh.faces
    ref = np.zeros_like(v)
    # first incident edge per vertex: vertex f[:,c] -> f[:,(c+1)%3]
    for c in (2, 1, 0):  # later writes win: the lowest corner index of the first face
        ref[f[::-1, c]] = v[f[::-1, (c + 1) % 3]] - v[f[::-1, c]]
    x = ref - (ref * n).sum(1, keepdims=True) * n
    bad = np.linalg.norm(x, axis=1) < 1e-12
    if bad.any():  # fall back to a coordinate axis not parallel to n
        alt = np.where(np.abs(n[bad, 0:1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        x[bad] = alt - (alt * n[bad]).sum(1, keepdims=True) * n[bad]
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(n, x)
    return np.stack([x, y, n], axis=1)


def gradient_operators(mesh: Mesh, reg: float = 1e-5) -> GradientOperators:
    """Gradient of vertex functions by local least squares over the one-ring.

    For vertex ``i`` with neighbours ``j`` the edge vectors ``e_ij = x_j - x_i`` are
    written in ``i``'s tangent frame (2D) and the gradient ``g_i`` solves
    ``min Σ_j (e_ijᵀ g_i - (f_j - f_i))²`` (+ ``reg`` · mean |e|² · |g_i|² for
    stability), as DiffusionNet does (Sharp et al. 2022, sec. 3.3 and its appendix).
    Exact for linear functions on the tangent plane.
    """
    from partialmatch.mesh import edges as mesh_edges

    n_v = mesh.n_verts
    frames = tangent_frames(mesh)
    e = mesh_edges(mesh.faces)
    src = np.concatenate([e[:, 0], e[:, 1]])
    dst = np.concatenate([e[:, 1], e[:, 0]])
    d = mesh.vertices[dst] - mesh.vertices[src]
    u = np.einsum("ek,ek->e", d, frames[src, 0])
    w = np.einsum("ek,ek->e", d, frames[src, 1])
    # normal equations per vertex: [[Σuu, Σuw], [Σuw, Σww]]
    suu = np.bincount(src, u * u, n_v)
    suw = np.bincount(src, u * w, n_v)
    sww = np.bincount(src, w * w, n_v)
    scale = np.bincount(src, u * u + w * w, n_v) / np.maximum(np.bincount(src, minlength=n_v), 1)
    r = reg * np.maximum(scale, 1e-300)
    a, b, c = suu + r, suw, sww + r
    det = a * c - b * b
    det[det == 0] = 1.0
    # inverse [[c, -b], [-b, a]] / det applied to (u, w)
    cu = (c[src] * u - b[src] * w) / det[src]
    cw = (-b[src] * u + a[src] * w) / det[src]
    rows = np.concatenate([src, np.arange(n_v)])

    def assemble(coef: np.ndarray) -> sp.csr_matrix:
        diag = -np.bincount(src, coef, n_v)
        return sp.csr_matrix((np.concatenate([coef, diag]), (rows, np.concatenate([dst, np.arange(n_v)]))),
                             shape=(n_v, n_v))

    return GradientOperators(frames=frames, grad_x=assemble(cu), grad_y=assemble(cw))


def get_gradient_operators(mesh: Mesh, cache: Cache | None | bool = True) -> GradientOperators:
    """:func:`gradient_operators` through the disk cache (same conventions as :func:`get_operators`)."""
    if cache is True:
        cache = default_cache()
    if not cache:
        return gradient_operators(mesh)
    key = cache.key("gradients", GRADIENT_VERSION, mesh.vertices, mesh.faces)
    entry = cache.load(key)
    n = mesh.n_verts
    if entry is not None:
        try:
            gx = sp.csr_matrix((entry["gx_data"], entry["gx_indices"], entry["gx_indptr"]), shape=(n, n))
            gy = sp.csr_matrix((entry["gy_data"], entry["gy_indices"], entry["gy_indptr"]), shape=(n, n))
            if entry["frames"].shape == (n, 3, 3):
                return GradientOperators(entry["frames"], gx, gy)
        except (KeyError, ValueError):
            pass
    g = gradient_operators(mesh)
    cache.save(key, frames=g.frames, gx_data=g.grad_x.data, gx_indices=g.grad_x.indices, gx_indptr=g.grad_x.indptr,
               gy_data=g.grad_y.data, gy_indices=g.grad_y.indices, gy_indptr=g.grad_y.indptr)
    return g


# ---------------------------------------------------------------- graph distances

def edge_graph(mesh: Mesh) -> sp.csr_matrix:
    """The mesh's edge graph ``(n_verts, n_verts)``, symmetric, weighted by edge length."""
    from partialmatch.mesh import edges

    e = edges(mesh.faces)
    w = np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1)
    n = mesh.n_verts
    return sp.coo_matrix((np.r_[w, w], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n)).tocsr()


def dijkstra_rows(graph: sp.csr_matrix, sources: np.ndarray) -> np.ndarray:
    """Shortest-path lengths ``(s, n)`` from ``sources`` ``(s,)`` in a symmetric
    ``graph`` (an :func:`edge_graph`; unreachable: ``inf``). Its directed distances are
    the undirected ones, the same numbers, without scipy's undirected pass over the
    transpose (faster: benchmarks/anchor_steps_speed.py)."""
    from scipy.sparse.csgraph import dijkstra

    return np.atleast_2d(dijkstra(graph, directed=True, indices=np.asarray(sources, dtype=np.int64)))


def graph_distances(mesh: Mesh, sources: np.ndarray, unreachable: float = np.inf,
                    graph: sp.csr_matrix | None = None) -> np.ndarray:
    """Shortest edge-path lengths from each of ``sources`` ``(s,)`` to every vertex,
    ``(s, n_verts)`` (Dijkstra; an upper bound on the geodesic distance, close to it on
    a regular mesh). Vertices in other connected components get ``unreachable``.
    ``graph``: the mesh's :func:`edge_graph`, if the caller already has it."""
    D = dijkstra_rows(edge_graph(mesh) if graph is None else graph, sources)
    if np.isfinite(unreachable):
        D[~np.isfinite(D)] = unreachable
    return D


def within_distance(graph: sp.csr_matrix, sources: np.ndarray, radius: float) -> np.ndarray:
    """``(n_verts,)`` bool: the vertices at edge-path length at most ``radius`` from
    any of ``sources`` ``(s,)`` in ``graph`` (a mesh's :func:`edge_graph`; one
    multi-source Dijkstra, stopped at ``radius``). No sources: none."""
    from scipy.sparse.csgraph import dijkstra

    src = np.unique(np.asarray(sources, dtype=np.int64).ravel())
    if not len(src):
        return np.zeros(graph.shape[0], dtype=bool)
    if not radius >= 0:
        raise ValueError(f"radius must be non-negative, got {radius!r}")
    return np.isfinite(dijkstra(graph, directed=True, indices=src, min_only=True, limit=float(radius)))


def _serve_rows(conn, buffer) -> None:
    """A :class:`DistanceWorker`'s process: answers each ``(token, csr, sources)`` on
    ``conn`` with the ``(s, n)`` Dijkstra rows on the graph ``token`` names, its CSR
    ``(data, indices, indptr, shape)`` sent with the first job on it (``None`` after;
    the last 8 are kept): ``("shared", (s, n))`` with the rows written to the start of
    ``buffer`` (memory shared with the caller; ``None``: none) where they fit, else
    ``("rows", rows)``; ``("missing", None)`` for a graph it does not keep, or
    ``("error", text)``. Stops on ``None`` or a closed connection."""
    graphs: dict[int, sp.csr_matrix] = {}
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        token, csr, sources = job
        try:
            if csr is not None:
                data, indices, indptr, shape = csr
                graphs[token] = sp.csr_matrix((data, indices, indptr), shape=shape)
                while len(graphs) > 8:
                    del graphs[next(iter(graphs))]
            if token not in graphs:
                answer = ("missing", None)
            else:
                D = dijkstra_rows(graphs[token], sources)
                if buffer is not None and D.nbytes <= len(buffer):
                    np.frombuffer(buffer, dtype=D.dtype, count=D.size)[:] = D.ravel()
                    answer = ("shared", D.shape)
                else:
                    answer = ("rows", D)
        except Exception as e:                       # sent back; the caller computes the rows itself
            answer = ("error", f"{type(e).__name__}: {e}")
        conn.send(answer)


def serve_rows_on(conn_fd: int, buffer_fd: int, buffer_bytes: int) -> None:
    """The entry point of a :class:`DistanceWorker`'s process: :func:`_serve_rows` on the
    connection ``conn_fd`` (a socket) and the shared buffer ``buffer_fd`` (``-1``: none),
    after saying it is ready."""
    import mmap
    from multiprocessing.connection import Connection

    conn = Connection(conn_fd)
    buffer = mmap.mmap(buffer_fd, buffer_bytes) if buffer_fd >= 0 else None
    conn.send(("ready", None))
    _serve_rows(conn, buffer)


#: what a :class:`DistanceWorker`'s interpreter runs: this module (not torch), from the
#: caller's ``sys.path``; an import error is sent back rather than printed
_WORKER_CODE = """import sys
try:
    sys.path[:0] = {path!r}
    from partialmatch.geometry import serve_rows_on
except BaseException as e:
    from multiprocessing.connection import Connection
    Connection({conn}).send(("error", f"{{type(e).__name__}}: {{e}}"))
    raise SystemExit(1)
serve_rows_on({conn}, {buffer}, {size})
"""


def _stop_worker(conn, process) -> None:
    try:
        conn.send(None)
    except (OSError, ValueError):
        pass
    try:
        process.wait(timeout=5)
    except Exception:
        process.kill()
        process.wait()
    conn.close()


class DistanceWorker:
    """A second process that computes part of each :class:`GraphDistances` call's rows
    while this one computes the rest, so that graph distances use two cores: scipy's
    Dijkstra holds the GIL, so a second thread would not run beside it (measured:
    64 rows of a 10 000-vertex shape took as long on two threads as on one). Each row is
    Dijkstra's from its source alone, so the rows, and everything computed from them,
    are the same numbers with or without the worker, bit for bit.

    The process is a fresh interpreter (``sys.executable``) that imports only numpy,
    scipy and this module, started in the background when the worker is made (about
    0.3 s; calls before it is ready compute every row here). Not a fork: a forked child
    keeps every page of this process that this process later writes (measured: 190 MiB
    with the network loaded, and a large pair's operators would stay too), and not
    ``multiprocessing``'s ``spawn``, which runs the importing script's top level again
    where it lacks a ``__main__`` guard. It talks over a socket written and read by the
    calling thread itself (a ``concurrent.futures`` pool hands jobs over in a helper
    thread, which waits for the GIL that Dijkstra holds here, so the worker would start
    only after this process's half), and sends the rows back through shared memory
    (``os.memfd_create``; through the socket where that is missing or the rows do not
    fit). Calls asking for fewer than ``min_rows`` rows compute every row here. A worker
    that fails is not used again (the rows are then all computed here, and
    :attr:`failed` says why). It takes one core: make one only where two are free for
    this process (the matchers make one when torch may use two threads or more). Shut
    down with :meth:`close`, or when it is garbage-collected or the interpreter exits.
    :attr:`available`: on POSIX systems (it passes file descriptors), where
    ``sys.executable`` is a Python interpreter."""

    #: whether a worker can be started here: on POSIX (file descriptors passed on), from a
    #: Python interpreter (an embedding program's ``sys.executable`` is not one)
    available: ClassVar[bool] = os.name == "posix" and os.path.basename(sys.executable or "").startswith("python")

    def __init__(self, min_rows: int = 8, buffer_bytes: int = 64 * 2 ** 20):
        import mmap
        import socket
        import subprocess
        import weakref
        from multiprocessing.connection import Connection

        self.min_rows = int(min_rows)
        mine, theirs = socket.socketpair()
        self._conn = Connection(mine.detach())
        buffer_fd, self._buffer = -1, None
        if hasattr(os, "memfd_create") and buffer_bytes > 0:     # rows come back through shared memory
            buffer_fd = os.memfd_create("partialmatch-distances")
            os.ftruncate(buffer_fd, int(buffer_bytes))
            self._buffer = mmap.mmap(buffer_fd, int(buffer_bytes))
        code = _WORKER_CODE.format(path=list(sys.path), conn=theirs.fileno(), buffer=buffer_fd,
                                   size=int(buffer_bytes))
        env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
        try:
            self._process = subprocess.Popen([sys.executable, "-c", code], env=env, stdin=subprocess.DEVNULL,
                                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                             pass_fds=[theirs.fileno()] + ([buffer_fd] if buffer_fd >= 0 else []))
        finally:
            theirs.close()
            if buffer_fd >= 0:
                os.close(buffer_fd)                  # the mapping keeps the memory
        self._ready = False
        self._tokens: dict[int, int] = {}        # id(graph) -> token, for graphs sent
        self._graphs: dict[int, sp.csr_matrix] = {}   # token -> graph (kept so that its id is not reused)
        self._next = 0
        self.failed: str | None = None
        self._finalizer = weakref.finalize(self, _stop_worker, self._conn, self._process)

    @property
    def ready(self) -> bool:
        """Whether the process has started (without waiting for it) and not failed."""
        if not self._ready and self.failed is None and self._conn.poll():
            try:
                kind, text = self._conn.recv()
                self._ready = kind == "ready"
                if not self._ready:
                    self._fail(text or kind)
            except (EOFError, OSError) as e:         # it exited before saying it was ready
                self._fail(f"{type(e).__name__}: the worker process ended ({e})")
        return self._ready and self.failed is None

    def _fail(self, why: str) -> None:
        self.failed = why
        self._process.kill()                         # it may still owe an answer
        self._finalizer()

    def close(self) -> None:
        """Shut the process down (later calls compute every row here)."""
        self.failed = self.failed or "closed"
        self._finalizer()

    def _send(self, graph: sp.csr_matrix, sources: np.ndarray, resend: bool = False) -> None:
        token = self._tokens.get(id(graph))
        send = token is None or resend
        if token is None:
            token, self._next = self._next, self._next + 1
            self._tokens[id(graph)], self._graphs[token] = token, graph
            while len(self._graphs) > 8:                 # the worker keeps as many
                old = next(iter(self._graphs))
                self._tokens.pop(id(self._graphs.pop(old)), None)
        csr = (graph.data, graph.indices, graph.indptr, graph.shape) if send else None
        self._conn.send((token, csr, sources))

    def rows(self, graph: sp.csr_matrix, sources: np.ndarray) -> np.ndarray:
        """:func:`dijkstra_rows` ``(s, n)`` from ``sources`` ``(s,)`` on ``graph``, about
        half of them in the worker once it is ready."""
        src = np.asarray(sources, dtype=np.int64)
        if len(src) < self.min_rows or not self.ready:
            return dijkstra_rows(graph, src)
        half = len(src) // 2
        try:
            self._send(graph, src[half:])
            mine = dijkstra_rows(graph, src[:half])
            kind, theirs = self._conn.recv()
            if kind == "missing":                    # the worker no longer keeps the graph
                self._send(graph, src[half:], resend=True)
                kind, theirs = self._conn.recv()
            if kind == "shared":
                theirs = np.frombuffer(self._buffer, dtype=np.float64, count=int(np.prod(theirs))).reshape(theirs)
            elif kind != "rows":
                raise RuntimeError(theirs or kind)
        except BaseException as e:     # a dead or broken worker, or an interrupt: not used again
            self._fail(f"{type(e).__name__}: {e}")
            if not isinstance(e, Exception):
                raise
            return dijkstra_rows(graph, src)
        return np.vstack([mine, theirs])


class WorkerSlot:
    """Where matchers get their :class:`DistanceWorker` (``enabled``): made when first
    asked for with two threads or more to use, for a mesh of at least ``min_verts``
    vertices, then kept; ``None`` when disabled, with fewer threads, for a smaller mesh
    (its rows cost little; the small meshes of the tests start no process), where no
    worker can be started (:attr:`DistanceWorker.available`) or after the worker failed
    (it is not made again). Matchers given one slot (a benchmark's fold models) share
    its one process."""

    def __init__(self, enabled: bool = True, min_verts: int = 4000):
        self.enabled = bool(enabled)
        self.min_verts = int(min_verts)
        self._worker: DistanceWorker | None = None

    @classmethod
    def of(cls, value: "bool | WorkerSlot") -> "WorkerSlot":
        """A matcher's ``distance_worker`` argument as a slot: the slot given (shared), or
        a new one of its own (``True``) or a disabled one (``False``)."""
        return value if isinstance(value, WorkerSlot) else cls(value)

    def get(self, threads: int, n_verts: int | None = None) -> DistanceWorker | None:
        """The worker for a pair whose larger mesh has ``n_verts`` vertices (``None``:
        any size), with ``threads`` threads to use."""
        if not self.enabled or threads < 2 or not DistanceWorker.available:
            return None
        if n_verts is not None and n_verts < self.min_verts:
            return None
        if self._worker is None:
            self._worker = DistanceWorker()
        return self._worker if self._worker.failed is None else None


class GraphDistances:
    """:func:`graph_distances` on one mesh, each source's row computed once and kept for
    later calls (up to ``max_bytes`` of rows, the least recently used dropped first),
    with the mesh's edge graph and connected components built once, when first needed
    (so making one costs nothing until it is asked for distances).

    For the calls on one pair that ask again for sources they asked for before: the
    consistency filter, each round of the spreading, the orientation search's candidates
    and the re-posed pass. On three CUTS pairs 20–40 % of the rows asked for repeat
    (``benchmarks/anchor_steps_speed.py``; docs/status.md, "New in stop 29"). Dijkstra
    finds each source's row on its own, so a row is the same whichever other sources it
    was computed with, and the distances are those of :func:`graph_distances`, bit for
    bit. Memory: up to ``max_bytes`` per mesh (128 MiB: about 1,700 rows of a 10,000-vertex
    shape, 80 of a 200,000-vertex one).

    ``computed`` counts the rows computed, ``asked`` those asked for. ``worker``: a
    :class:`DistanceWorker` that computes about half of each call's new rows in a
    second process (the same numbers)."""

    def __init__(self, mesh: Mesh, max_bytes: int = 128 * 2 ** 20, worker: DistanceWorker | None = None):
        self.mesh = mesh
        self.worker = worker
        self._graph: sp.csr_matrix | None = None
        self.max_rows = max(0, int(max_bytes // (8 * max(mesh.n_verts, 1))))   # 0: none kept
        self._rows: dict[int, np.ndarray] = {}          # insertion order = least recently used first
        self._components: np.ndarray | None = None
        self.computed = 0
        self.asked = 0

    @property
    def graph(self) -> sp.csr_matrix:
        """The mesh's :func:`edge_graph`."""
        if self._graph is None:
            self._graph = edge_graph(self.mesh)
        return self._graph

    @property
    def components(self) -> np.ndarray:
        """Each vertex's connected component ``(n_verts,)``."""
        if self._components is None:
            from scipy.sparse.csgraph import connected_components

            self._components = connected_components(self.graph, directed=False)[1]
        return self._components

    def __call__(self, sources: np.ndarray, unreachable: float = np.inf) -> np.ndarray:
        """Distances ``(s, n_verts)`` from ``sources`` ``(s,)``, as
        :func:`graph_distances` gives them (a new array, the caller's to change)."""
        src = np.asarray(sources, dtype=np.int64).ravel()
        n = self.mesh.n_verts
        if len(src) and (src.min() < 0 or src.max() >= n):
            raise IndexError(f"graph distance sources must lie in [0, {n}), got {src.min()}..{src.max()}")
        missing = np.unique(src[[int(v) not in self._rows for v in src]]) if len(src) else src
        rows_of = self.worker.rows if self.worker is not None else dijkstra_rows
        rows = rows_of(self.graph, missing) if len(missing) else []
        new = dict(zip(missing.tolist(), rows))
        got = {v: new[v] if v in new else self._rows.pop(v) for v in dict.fromkeys(src.tolist())}
        D = np.array([got[v] for v in src.tolist()]).reshape(len(src), n)
        self._rows.update(got)                              # most recently used last
        for v in list(self._rows)[:max(0, len(self._rows) - self.max_rows)]:
            del self._rows[v]
        self.computed += len(missing)
        self.asked += len(src)
        if np.isfinite(unreachable):
            D[~np.isfinite(D)] = unreachable
        return D
