"""Training-free spectral point descriptors: the Heat Kernel Signature and the Wave
Kernel Signature, computed from Laplace–Beltrami eigenpairs.

Both take ``evals (k,)`` ascending and ``evecs (n_verts, k)`` M-orthonormal (as from
:func:`partialmatch.geometry.get_operators`); eigenpairs with ``λ ≤ 0`` (the constant
Neumann mode) are skipped where they carry no information. Both are invariant to
the eigenvectors' signs and, within an eigenvalue's multiplicity, to the choice of
basis (they depend on ``Σ_j φ_j(x)²`` per eigenvalue), hence to isometries.
"""

from __future__ import annotations

import numpy as np


def _positive(evals: np.ndarray, evecs: np.ndarray, tol: float = 1e-8) -> tuple[np.ndarray, np.ndarray]:
    evals = np.asarray(evals, dtype=np.float64)
    evecs = np.asarray(evecs, dtype=np.float64)
    keep = evals > tol * max(float(np.abs(evals).max()), 1e-300)
    if keep.sum() < 2:
        raise ValueError("need at least two positive eigenvalues for a spectral descriptor")
    return evals[keep], evecs[:, keep]


def hks_times(evals: np.ndarray, n_times: int = 16) -> np.ndarray:
    """Log-spaced diffusion times ``(n_times,)`` from ``4 ln 10 / λ_max`` to ``4 ln 10 / λ_1``
    (Sun, Ovsjanikov & Guibas 2009, sec. 5)."""
    lam, _ = _positive(evals, np.zeros((1, len(evals))))
    return np.geomspace(4 * np.log(10) / lam[-1], 4 * np.log(10) / lam[0], n_times)


def hks(evals: np.ndarray, evecs: np.ndarray, n_times: int = 16, times: np.ndarray | None = None,
        scale_invariant: bool = False) -> np.ndarray:
    """Heat Kernel Signature ``(n_verts, n_times)``: ``h(x, t) = Σ_i exp(-λ_i t) φ_i(x)²``.

    Args:
        times: diffusion times; default :func:`hks_times`.
        scale_invariant: divide each column by its heat trace ``Σ_i exp(-λ_i t)``, so that
            columns have comparable magnitude (the "scaled HKS" normalisation).
    """
    lam, phi = _positive(evals, evecs)
    t = hks_times(evals, n_times) if times is None else np.asarray(times, dtype=np.float64)
    coefs = np.exp(-np.outer(lam, t))  # (k, T)
    out = (phi ** 2) @ coefs
    if scale_invariant:
        out /= coefs.sum(0, keepdims=True)
    return out


def wks(evals: np.ndarray, evecs: np.ndarray, n_descr: int = 100, variance: float = 6.0,
        normalize: bool = True) -> np.ndarray:
    """Wave Kernel Signature ``(n_verts, n_descr)`` (Aubry, Schlickewei & Cremers 2011).

    ``w(x, e) = Σ_i φ_i(x)² g_e(λ_i) / Σ_i g_e(λ_i)`` with log-normal band filters
    ``g_e(λ) = exp(-(e - log λ)² / 2σ²)``, energies ``e`` evenly spaced in
    ``[log λ_1 + 2σ, log λ_max - 2σ]`` and ``σ = variance · (log λ_max - log λ_1) / n_descr``
    (the authors' code uses ``variance = 6``).

    Args:
        normalize: divide each descriptor channel by its L2 norm over vertices
            (not mass-weighted), so channels weigh equally in a nearest-neighbour search.
    """
    lam, phi = _positive(evals, evecs)
    loglam = np.log(lam)
    e_min, e_max = loglam[0], loglam[-1]
    sigma = variance * (e_max - e_min) / n_descr
    energies = np.linspace(e_min + 2 * sigma, e_max - 2 * sigma, n_descr)
    coefs = np.exp(-((energies[None, :] - loglam[:, None]) ** 2) / (2 * sigma ** 2))  # (k, E)
    out = (phi ** 2) @ coefs / coefs.sum(0, keepdims=True)
    if normalize:
        out /= np.maximum(np.linalg.norm(out, axis=0, keepdims=True), 1e-300)
    return out
