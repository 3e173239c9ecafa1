"""Functional maps between a full shape and a partial shape: the differentiable
regularised functional-map layer used to train the feature extractor (paper sec. 4.2,
eq. 3; regularisation of Donati, Sharma & Ovsjanikov 2020), the ground-truth map
from a point correspondence, and the spectral loss.

Convention (paper eq. 3): ``C`` is ``(k_full, k_partial)`` and maps a function's
coefficients in the partial basis ``Ψ`` to coefficients in the full basis ``Φ``:
``C Ψᵀ M_p F_p ≈ Φᵀ M_f F_f``.

Ground truth (the mass-weighted projection, chosen here and used throughout): a
function ``g`` on the partial, extended by zero to the full through the
correspondence ``π`` (partial vertex -> full point), has full-basis coefficients
``Φᵀ M_f ĝ ≈ Σ_i m_p[i] Φ(π(i)) g(i)``; with ``g = Ψ c`` this gives

    C_gt = Φ(π)ᵀ diag(m_p ⊙ matched) Ψ          (k_full, k_partial)

where ``Φ(π)`` ``(n_p, k_full)`` interpolates the full eigenvectors at the matched
points (barycentric) and unmatched partial vertices get weight 0. For a mesh and
itself ``C_gt = Φᵀ M Φ = I``. Because the partial covers only part of the full
shape, ``Φᵀ M_f F_f`` of the *whole* full shape is not ``C Ψᵀ M_p F_p``; training
therefore (optionally) restricts the full side to the ground-truth overlap
(``full_weights``), as DPFM does with its overlap masks (Attaiki et al. 2021, sec. 4).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn


@dataclass
class FMapConfig:
    """Settings of :class:`FMapLayer`.

    ``lam``: weight of the Laplacian-commutativity term (Donati et al. 2020 use 1e-3);
    ``gamma``: resolvent exponent (Donati et al. 2020: 0.5); ``k_full``/``k_partial``:
    basis sizes (DPFM on SHREC'16 CUTS: 50 and 50, Attaiki et al. 2021);
    ``normalize_features``: L2-normalise each vertex's features before the solve. The
    regularised solve is not scale invariant: features that grow make ``lam``
    negligible and the solve ill-conditioned. Measured on faust-cuts (HKS input,
    epoch 6): features of magnitude ~10⁴ (CUTS models: ~10⁻²) and spectral losses up
    to 1.5·10⁷ on single pairs, after which training diverged; normalised features
    bound the scale (the anchors use the cosine anyway). Off by default, as the
    shipped CUTS models were trained without it.
    """

    k_full: int = 50
    k_partial: int = 50
    lam: float = 1e-3
    gamma: float = 0.5
    normalize_features: bool = False

    def to_dict(self) -> dict:
        return asdict(self)


def resolvent_mask(evals_full: torch.Tensor, evals_partial: torch.Tensor, gamma: float = 0.5) -> torch.Tensor:
    """Resolvent commutativity weights ``(k_full, k_partial)`` (Donati et al. 2020, eq. 6).

    With eigenvalues scaled by their common maximum and ``μ = λ^γ``:
    ``W_ij = (μ_f,i/(μ_f,i²+1) - μ_p,j/(μ_p,j²+1))² + (1/(μ_f,i²+1) - 1/(μ_p,j²+1))²``;
    zero where the eigenvalues agree, so the penalty ``Σ W_ij C_ij²`` favours maps that
    commute with the (resolvent of the) Laplacian.
    """
    scale = torch.maximum(evals_full.max(), evals_partial.max()).clamp(min=1e-12)
    mf = (evals_full.clamp(min=0) / scale) ** gamma
    mp = (evals_partial.clamp(min=0) / scale) ** gamma
    re = mf[:, None] / (mf[:, None] ** 2 + 1) - mp[None, :] / (mp[None, :] ** 2 + 1)
    im = 1 / (mf[:, None] ** 2 + 1) - 1 / (mp[None, :] ** 2 + 1)
    return re ** 2 + im ** 2


def spectral_coefficients(evecs: torch.Tensor, mass: torch.Tensor, F: torch.Tensor) -> torch.Tensor:
    """``Φᵀ M F``: ``(k, d)`` coefficients of features ``F (n, d)``."""
    return evecs.T @ (mass[:, None] * F)


def solve_fmap(A: torch.Tensor, B: torch.Tensor, evals_full: torch.Tensor, evals_partial: torch.Tensor,
               lam: float = 1e-3, gamma: float = 0.5) -> torch.Tensor:
    """``C = argmin ||A - C B||_F² + lam Σ_ij W_ij C_ij²`` ``(k_full, k_partial)``.

    ``A (k_full, d)`` full coefficients, ``B (k_partial, d)`` partial coefficients,
    ``W`` the :func:`resolvent_mask`. Row ``i`` has the closed form
    ``c_i = (B Bᵀ + lam diag(W_i))⁻¹ B a_i`` (Donati et al. 2020), solved for all rows
    at once; differentiable in ``A`` and ``B``. A ridge of 1e-8 × mean(diag(B Bᵀ)) is
    added to every system so that rank-deficient features do not make it singular.
    """
    W = resolvent_mask(evals_full, evals_partial, gamma)  # (kf, kp)
    BBt = B @ B.T  # (kp, kp)
    rhs = A @ B.T  # (kf, kp) : row i = (B a_i)ᵀ
    systems = BBt[None, :, :] + lam * torch.diag_embed(W)  # (kf, kp, kp)
    # a tiny ridge (1e-8 of the mean feature energy) keeps rank-deficient systems solvable
    ridge = 1e-8 * BBt.diagonal().mean().detach().clamp(min=1e-30)
    systems = systems + ridge * torch.eye(B.shape[0], dtype=B.dtype, device=B.device)
    return torch.linalg.solve(systems, rhs[:, :, None])[:, :, 0]


class FMapLayer(nn.Module):
    """Features of a full and a partial shape -> functional map ``C`` ``(k_full, k_partial)`` (paper eq. 3)."""

    def __init__(self, cfg: FMapConfig | None = None):
        super().__init__()
        self.cfg = cfg or FMapConfig()

    def forward(self, feat_full: torch.Tensor, feat_partial: torch.Tensor, evecs_full: torch.Tensor,
                mass_full: torch.Tensor, evals_full: torch.Tensor, evecs_partial: torch.Tensor,
                mass_partial: torch.Tensor, evals_partial: torch.Tensor,
                full_weights: torch.Tensor | None = None) -> torch.Tensor:
        """``full_weights (n_f,)``: optional weights (e.g. the ground-truth overlap indicator)
        multiplying the full shape's mass in ``Φᵀ M_f F_f``."""
        kf, kp = self.cfg.k_full, self.cfg.k_partial
        if self.cfg.normalize_features:
            feat_full = nn.functional.normalize(feat_full, dim=1)
            feat_partial = nn.functional.normalize(feat_partial, dim=1)
        mf = mass_full if full_weights is None else mass_full * full_weights
        A = spectral_coefficients(evecs_full[:, :kf], mf, feat_full)
        B = spectral_coefficients(evecs_partial[:, :kp], mass_partial, feat_partial)
        return solve_fmap(A, B, evals_full[:kf], evals_partial[:kp], self.cfg.lam, self.cfg.gamma)


def interpolate_rows(values: np.ndarray, corr_vertices: np.ndarray, corr_weights: np.ndarray | None) -> np.ndarray:
    """Values at correspondence points: ``Σ_c w[:, c] values[v[:, c]]`` ``(n_p, ...)``.

    ``corr_vertices`` ``(n_p,)`` (vertex correspondence) or ``(n_p, 3)`` with
    barycentric ``corr_weights`` ``(n_p, 3)``.
    """
    v = np.asarray(corr_vertices)
    if v.ndim == 1:
        return values[v]
    w = np.asarray(corr_weights, dtype=np.float64)
    return np.einsum("pc,pc...->p...", w, values[v])


def gt_fmap(evecs_full: np.ndarray, evecs_partial: np.ndarray, mass_partial: np.ndarray,
            corr_vertices: np.ndarray, corr_weights: np.ndarray | None = None,
            matched: np.ndarray | None = None) -> np.ndarray:
    """Ground-truth ``C_gt = Φ(π)ᵀ diag(m_p ⊙ matched) Ψ`` ``(k_full, k_partial)``.

    Args:
        evecs_full: ``(n_f, k_full)`` M_f-orthonormal; evecs_partial: ``(n_p, k_partial)``.
        mass_partial: ``(n_p,)`` lumped areas of the partial.
        corr_vertices: ``(n_p,)`` full vertex per partial vertex, or ``(n_p, 3)`` triangle
            corners with ``corr_weights (n_p, 3)`` barycentric weights.
        matched: ``(n_p,)`` bool; rows without a match are ignored (default: all matched).
    """
    phi_pi = interpolate_rows(np.asarray(evecs_full, dtype=np.float64), corr_vertices, corr_weights)
    w = np.asarray(mass_partial, dtype=np.float64).copy()
    if matched is not None:
        w = w * np.asarray(matched, dtype=bool)
    return phi_pi.T @ (w[:, None] * np.asarray(evecs_partial, dtype=np.float64))


def spectral_loss(C: torch.Tensor, C_gt: torch.Tensor) -> torch.Tensor:
    """``||C - C_gt||_F²`` (paper sec. 4.2)."""
    return ((C - C_gt) ** 2).sum()


# ---------------------------------------------------------------- test-time refinement

@dataclass(frozen=True)
class ZoomOutConfig:
    """Spectral upsampling of a point map (ZoomOut: Melzi, Ren, Rodolà, Sharma, Wonka &
    Ovsjanikov, SIGGRAPH Asia 2019, Alg. 1): alternate ``C`` from the map and the map
    from ``C`` while the basis grows from ``k_start`` to ``k_end`` by ``step``.

    ``sample``: partial vertices used in the iterations (the last step maps all of
    them; ZoomOut's own speed-up, sec. 5); ``seed`` draws that sample. The schedule
    (10 → 60 by 5; ZoomOut itself adds one eigenvector a step) is ours and was not tuned.
    """

    k_start: int = 10
    k_end: int = 60
    step: int = 5
    sample: int | None = 3000
    seed: int = 0


def nearest_rows(queries: np.ndarray, points: np.ndarray, chunk: int | None = None,
                 chunk_bytes: int = 16 * 2 ** 20, dtype: torch.dtype = torch.float32) -> np.ndarray:
    """For each row of ``queries`` ``(n_q, d)`` the index of the nearest row of
    ``points`` ``(n, d)`` in Euclidean distance; ``(n_q,)`` int64. Brute force by matrix
    products in ``dtype`` (float64 for ties as exact as a k-d tree's), so the cost is
    ``n_q · n · d`` whatever the data, where a k-d tree in many dimensions can approach
    it from far queries anyway. Queries go in chunks of ``chunk`` rows (default: as many
    as keep one ``(chunk, n)`` block within ``chunk_bytes``, at least 32), so memory
    stays bounded for large meshes. The default block (8 MiB of distances) stays in
    the processor's cache between the product and the arg-min: on two CUTS pairs'
    32-dimensional float64 signatures (5,202 and 3,799 × 10,000) a call took 0.12–0.23 s
    against 0.22–0.35 s with 256 MiB, with the same result
    (``benchmarks/anchor_steps_speed.py``; docs/status.md, "New in stop 25"). The arg-min
    is numpy's (the first of equal minima, as torch's): the 38 calls recorded on three
    CUTS pairs took 6.27 s against 7.09 s with torch's, with the same results
    (``anchor_steps_speed_stop29.json``, stop 29)."""
    X = torch.as_tensor(np.asarray(points), dtype=dtype)
    Q = torch.as_tensor(np.asarray(queries), dtype=dtype)
    if chunk is None:
        chunk = max(32, min(4096, int(chunk_bytes // (2 * X.element_size() * max(len(X), 1)))))
    xx = (X * X).sum(dim=1)
    Xt = X.T.contiguous()
    out = np.empty(len(Q), dtype=np.int64)
    with torch.no_grad():
        for s in range(0, len(Q), chunk):
            q = Q[s:s + chunk]
            # |x|² − 2 q·x in one fused product (half the memory traffic of two steps)
            d = torch.addmm(xx[None, :].expand(len(q), -1), q, Xt, beta=1.0, alpha=-2.0)
            out[s:s + chunk] = d.numpy().argmin(axis=1)   # numpy's: about 3× as fast as torch's here
    return out


def fmap_to_pointwise(C: np.ndarray, evecs_full: np.ndarray, evecs_partial: np.ndarray) -> np.ndarray:
    """The point map partial → full of ``C`` ``(k_full, k_partial)``: vertex ``j`` goes
    to the full vertex whose spectral embedding ``Φ[i]`` is nearest to ``(Ψ Cᵀ)[j]``
    (the convention of :func:`gt_fmap`: ``C ≈ Φ(π)ᵀ M_p Ψ``). Returns ``(n_p,)``."""
    return nearest_rows(np.asarray(evecs_partial) @ np.asarray(C).T, evecs_full)


def zoomout(T: np.ndarray, evecs_full: np.ndarray, evecs_partial: np.ndarray, mass_partial: np.ndarray,
            config: ZoomOutConfig = ZoomOutConfig()) -> np.ndarray:
    """Refine a point map partial → full ``T`` ``(n_p,)`` by ZoomOut.

    Args:
        evecs_full: ``(n_f, k)`` and evecs_partial ``(n_p, k)`` M-orthonormal
            eigenvectors (``k`` ≥ ``config.k_end``, else the schedule stops at ``k``).
        mass_partial: ``(n_p,)`` lumped areas of the partial.
    Returns: the refined map ``(n_p,)`` (full-vertex indices).
    """
    T = np.asarray(T, dtype=np.int64)
    n_p = len(T)
    k_end = min(config.k_end, evecs_full.shape[1], evecs_partial.shape[1])
    k_start = min(config.k_start, k_end)
    if config.sample is not None and config.sample < n_p:
        idx = np.sort(np.random.default_rng(config.seed).choice(n_p, config.sample, replace=False))
    else:
        idx = np.arange(n_p)
    m = np.asarray(mass_partial, dtype=np.float64)
    w = m[idx] * (m.sum() / m[idx].sum())           # the sample's mass stands for the whole
    Ts = T[idx]
    for k in range(k_start, k_end + 1, max(config.step, 1)):
        C = gt_fmap(evecs_full[:, :k], evecs_partial[idx, :k], w, Ts)
        Ts = fmap_to_pointwise(C, evecs_full[:, :k], evecs_partial[idx, :k])
    C = gt_fmap(evecs_full[:, :k_end], evecs_partial[idx, :k_end], w, Ts)
    return fmap_to_pointwise(C, evecs_full[:, :k_end], evecs_partial[:, :k_end])
