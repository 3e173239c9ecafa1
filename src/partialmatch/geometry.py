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

import warnings
from dataclasses import dataclass
from typing import Literal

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
OPERATORS_VERSION = "1"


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
    for sigma in (-1e-8 * scale, -1e-4 * scale, -1e-2 * scale):
        if n <= 2 * k + 50:
            break
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                # fixed random start vector: deterministic, and not an eigenvector
                # (a constant v0 is one, and then Lanczos can miss multiplicities)
                v0 = np.random.default_rng(0).standard_normal(n)
                evals, evecs = sla.eigsh(L, k=k, M=M, sigma=sigma, which="LM", tol=1e-10, v0=v0)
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
    order = np.argsort(evals)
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
