"""Functional-map layer, ground-truth map and spectral loss (partialmatch.fmaps)."""

import numpy as np
import pytest
import torch

from partialmatch.fmaps import (FMapConfig, FMapLayer, ZoomOutConfig, fmap_to_pointwise, gt_fmap, interpolate_rows,
                                nearest_rows, resolvent_mask, solve_fmap, spectral_loss, zoomout)
from partialmatch.geometry import compute_operators
from partialmatch.mesh import Mesh, normalize_area
from partialmatch.synthetic import icosphere

K = 12


def bumpy() -> Mesh:
    m = icosphere(2)
    v = m.vertices
    r = 1 + 0.15 * np.sin(3 * v[:, 0] + 1) * np.cos(2 * v[:, 1]) + 0.1 * v[:, 2] ** 3
    return normalize_area(m.with_vertices(v * r[:, None] * np.array([1.4, 1.0, 0.7])))[0]


@pytest.fixture(scope="module")
def isometry():
    """A mesh, a renumbered copy (operators recomputed) and the map copy vertex -> mesh vertex."""
    m = bumpy()
    perm = np.random.default_rng(0).permutation(m.n_verts)
    mp = Mesh(m.vertices[perm], np.argsort(perm)[m.faces], name="perm")
    return compute_operators(m, K), compute_operators(mp, K), perm


def test_resolvent_mask():
    ev = torch.tensor([0.0, 1.0, 4.0, 9.0])
    W = resolvent_mask(ev, ev)
    assert W.shape == (4, 4)
    torch.testing.assert_close(W.diagonal(), torch.zeros(4))
    assert (W >= 0).all()
    assert W[0, 3] > W[0, 1] > 0  # further apart in the spectrum -> larger penalty
    assert resolvent_mask(ev, ev[:2]).shape == (4, 2)


def test_gt_of_mesh_with_itself_is_identity(isometry):
    ops, _, _ = isometry
    C = gt_fmap(ops.evecs, ops.evecs, ops.mass, np.arange(len(ops.mass)))
    np.testing.assert_allclose(C, np.eye(K), atol=1e-8)


def test_gt_of_renumbered_copy_is_signed_diagonal(isometry):
    ops, opp, perm = isometry
    C = gt_fmap(ops.evecs, opp.evecs, opp.mass, perm)
    np.testing.assert_allclose(np.abs(np.diag(C)), 1.0, atol=1e-6)
    np.testing.assert_allclose(C - np.diag(np.diag(C)), 0.0, atol=1e-6)


def test_gt_ignores_unmatched_rows(isometry):
    ops, _, _ = isometry
    n = len(ops.mass)
    matched = np.ones(n, bool)
    matched[: n // 2] = False
    corr = np.arange(n)
    C = gt_fmap(ops.evecs, ops.evecs, ops.mass, np.where(matched, corr, 0), matched=matched)
    expect = ops.evecs[matched].T @ (ops.mass[matched, None] * ops.evecs[matched])
    np.testing.assert_allclose(C, expect, atol=1e-12)


def test_barycentric_interpolation():
    vals = np.array([[0.0, 1.0], [10.0, 11.0], [20.0, 21.0]])
    out = interpolate_rows(vals, np.array([[0, 1, 2], [2, 2, 2]]), np.array([[0.5, 0.25, 0.25], [1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(out, [[7.5, 8.5], [20.0, 21.0]])


def test_layer_recovers_known_map_on_isometry(isometry):
    """Features = the same random functions on both copies -> the layer returns C_gt."""
    ops, opp, perm = isometry
    rng = np.random.default_rng(1)
    F_full = ops.evecs @ rng.standard_normal((K, 40))  # band-limited features
    F_part = F_full[perm]
    t = lambda a: torch.tensor(a, dtype=torch.float64)  # noqa: E731
    layer = FMapLayer(FMapConfig(k_full=K, k_partial=K))
    C = layer(t(F_full), t(F_part), t(ops.evecs), t(ops.mass), t(ops.evals), t(opp.evecs), t(opp.mass), t(opp.evals))
    C_gt = gt_fmap(ops.evecs, opp.evecs, opp.mass, perm)
    np.testing.assert_allclose(C.numpy(), C_gt, atol=1e-3)
    assert float(spectral_loss(C, t(C_gt))) < 1e-5


def test_normalized_features_make_the_map_scale_free(isometry):
    """With ``normalize_features`` the map does not change when the features of some
    vertices are scaled up (without it, it does: growing features silence ``lam``)."""
    ops, opp, perm = isometry
    rng = np.random.default_rng(2)
    F_full = ops.evecs @ rng.standard_normal((K, 40))
    F_part = F_full[perm]
    scale = np.where(np.arange(len(F_part)) % 3 == 0, 1e4, 1.0)[:, None]
    t = lambda a: torch.tensor(a, dtype=torch.float64)  # noqa: E731
    args = (t(ops.evecs), t(ops.mass), t(ops.evals), t(opp.evecs), t(opp.mass), t(opp.evals))
    maps = {}
    for norm in (False, True):
        layer = FMapLayer(FMapConfig(k_full=K, k_partial=K, normalize_features=norm))
        maps[norm] = (layer(t(F_full), t(F_part), *args), layer(t(F_full), t(F_part * scale), *args))
    torch.testing.assert_close(maps[True][0], maps[True][1], atol=1e-8, rtol=0)
    assert float((maps[False][0] - maps[False][1]).abs().max()) > 1e-3


def test_regularisation_prefers_commuting_maps():
    """With too few features the problem is underdetermined; the mask picks the
    solution that does not mix distant frequencies."""
    ev = torch.tensor([0.0, 1.0, 2.0, 50.0], dtype=torch.float64)
    B = torch.tensor([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0]], dtype=torch.float64)
    A = B.clone()
    C = solve_fmap(A, B, ev, ev, lam=1e-2)
    # rows 2, 3 have no data: regularised to 0; the data block is reproduced
    torch.testing.assert_close(C[:2, :2], torch.eye(2, dtype=torch.float64), atol=1e-2, rtol=0)
    assert C[2:].abs().max() < 1e-6


def test_layer_is_differentiable():
    torch.manual_seed(0)
    A = torch.randn(5, 9, dtype=torch.float64, requires_grad=True)
    B = torch.randn(4, 9, dtype=torch.float64, requires_grad=True)
    ef = torch.linspace(0, 10, 5, dtype=torch.float64)
    ep = torch.linspace(0, 12, 4, dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda a, b: solve_fmap(a, b, ef, ep, lam=0.1), (A, B))


def test_spectral_loss():
    C = torch.eye(3)
    assert float(spectral_loss(C, C)) == 0.0
    assert float(spectral_loss(C, torch.zeros(3, 3))) == pytest.approx(3.0)


def test_nearest_rows_matches_brute_force():
    rng = np.random.default_rng(0)
    X, Q = rng.standard_normal((300, 7)), rng.standard_normal((50, 7))
    brute = ((Q[:, None, :] - X[None]) ** 2).sum(-1).argmin(1)
    np.testing.assert_array_equal(nearest_rows(Q, X, chunk=16), brute)


def test_nearest_rows_float64_far_queries_in_many_dimensions():
    """In float64 it agrees with a k-d tree also for queries far from every point
    (the case a k-d tree in 32 dimensions is slow on), with the default chunking."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(1)
    X = rng.standard_normal((2000, 32))
    Q = np.vstack([X[:50] + 1e-3 * rng.standard_normal((50, 32)), 20.0 + rng.standard_normal((50, 32))])
    np.testing.assert_array_equal(nearest_rows(Q, X, dtype=torch.float64), cKDTree(X).query(Q)[1])


def test_nearest_rows_does_not_depend_on_the_chunking():
    """Chunks of the queries (the default's cache-sized blocks, one block of everything,
    a few rows) give the same nearest rows, in float32 and float64."""
    rng = np.random.default_rng(2)
    X, Q = rng.random((6000, 32)), rng.random((1500, 32))
    for dtype in (torch.float32, torch.float64):
        ref = nearest_rows(Q, X, dtype=dtype)
        np.testing.assert_array_equal(nearest_rows(Q, X, dtype=dtype, chunk_bytes=2 ** 30), ref)
        np.testing.assert_array_equal(nearest_rows(Q, X, dtype=dtype, chunk=7), ref)


def test_pointwise_map_of_the_true_fmap_is_the_true_map(isometry):
    ops, opp, perm = isometry
    C = gt_fmap(ops.evecs, opp.evecs, opp.mass, perm)
    assert np.mean(fmap_to_pointwise(C, ops.evecs, opp.evecs) == perm) > 0.95


@pytest.fixture(scope="module")
def isometry_fine():
    """As ``isometry``, on a finer mesh (642 vertices) with 40 eigenpairs."""
    fine = icosphere(3)
    v = fine.vertices
    r = 1 + 0.15 * np.sin(3 * v[:, 0] + 1) * np.cos(2 * v[:, 1]) + 0.1 * v[:, 2] ** 3
    m = normalize_area(fine.with_vertices(v * r[:, None] * np.array([1.4, 1.0, 0.7])))[0]
    perm = np.random.default_rng(1).permutation(m.n_verts)
    mp = Mesh(m.vertices[perm], np.argsort(perm)[m.faces], name="perm")
    return m, compute_operators(m, 40), compute_operators(mp, 40), perm


def test_zoomout_repairs_a_noisy_map(isometry_fine):
    """30 % of a true map replaced by random vertices: ZoomOut brings it back near the
    truth (mean Euclidean error a fraction of the noisy map's)."""
    m, ops, opp, perm = isometry_fine
    rng = np.random.default_rng(2)
    noisy = perm.copy()
    bad = rng.random(len(perm)) < 0.3
    noisy[bad] = rng.integers(0, m.n_verts, bad.sum())

    def err(T):
        return float(np.linalg.norm(m.vertices[T] - m.vertices[perm], axis=1).mean())

    cfg = ZoomOutConfig(k_start=5, k_end=40, step=5, sample=None)
    fixed = zoomout(noisy, ops.evecs, opp.evecs, opp.mass, cfg)
    assert fixed.shape == perm.shape and fixed.dtype == np.int64
    assert err(fixed) < 0.2 * err(noisy)
    # a sample of the partial vertices in the iterations still repairs it
    sampled = zoomout(noisy, ops.evecs, opp.evecs, opp.mass, ZoomOutConfig(5, 40, 5, sample=300, seed=0))
    assert err(sampled) < 0.3 * err(noisy)
    # the schedule is clipped to the eigenpairs available
    assert zoomout(noisy, ops.evecs[:, :20], opp.evecs[:, :20], opp.mass, cfg).shape == perm.shape
