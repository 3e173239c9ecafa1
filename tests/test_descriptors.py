"""HKS and WKS (partialmatch.descriptors)."""

from types import SimpleNamespace

import numpy as np
import pytest

from partialmatch.descriptors import hks, hks_times, wks
from partialmatch.geometry import compute_operators, laplacian
from partialmatch.synthetic import grid, icosphere


@pytest.fixture(scope="module")
def sphere_ops():
    # l = 0..2 complete: 1 + 3 + 5 = 9 eigenpairs (dense solve: exact multiplicities)
    import scipy.linalg

    L, mass = laplacian(icosphere(3))
    evals, evecs = scipy.linalg.eigh(L.toarray(), np.diag(mass), subset_by_index=(0, 8))
    return SimpleNamespace(evals=evals, evecs=evecs)


def strip_and_cylinder(n: int = 24):
    """A 3 x 1 strip and the same strip rolled isometrically onto a cylinder of radius 1."""
    g = grid(n)
    u, v = 3.0 * g.vertices[:, 0], g.vertices[:, 1]
    flat = g.with_vertices(np.stack([u, v, np.zeros_like(u)], 1))
    rolled = g.with_vertices(np.stack([np.sin(u), 1 - np.cos(u), v], 1))
    return flat, rolled


def test_hks_formula():
    evals = np.array([0.0, 1.0, 2.0])
    evecs = np.array([[1.0, 2.0, 3.0], [0.5, -1.0, 0.0]])
    out = hks(evals, evecs, times=np.array([0.5]))
    # λ = 0 (constant mode) is skipped
    np.testing.assert_allclose(out[:, 0], [4 * np.exp(-0.5) + 9 * np.exp(-1.0), 1 * np.exp(-0.5)])


def test_hks_times_span_spectrum():
    t = hks_times(np.array([0.0, 2.0, 5.0, 40.0]), 5)
    np.testing.assert_allclose([t[0], t[-1]], [4 * np.log(10) / 40.0, 4 * np.log(10) / 2.0])
    assert np.all(np.diff(t) > 0)


def test_descriptors_constant_on_sphere(sphere_ops):
    """Complete eigenspaces of a sphere: Σ_m φ_lm(x)² is the same at every point."""
    for d in (hks(sphere_ops.evals, sphere_ops.evecs, 4), wks(sphere_ops.evals, sphere_ops.evecs, 4, normalize=False)):
        spread = d.std(0) / d.mean(0)
        assert spread.max() < 0.01, spread


def test_invariant_to_eigenvector_signs(sphere_ops):
    flip = np.where(np.arange(9) % 2 == 0, 1.0, -1.0)
    for f in (hks, wks):
        np.testing.assert_allclose(f(sphere_ops.evals, sphere_ops.evecs * flip), f(sphere_ops.evals, sphere_ops.evecs))


def test_near_isometry_invariance_and_discrimination():
    """A rolled-up strip has nearly the same descriptors at corresponding vertices, and
    different points get different descriptors."""
    m, b = strip_and_cylinder()
    o1, o2 = compute_operators(m, 30), compute_operators(b, 30)
    for f in (lambda o: wks(o.evals, o.evecs, 32), lambda o: hks(o.evals, o.evecs, 16, scale_invariant=True)):
        d1, d2 = f(o1), f(o2)
        err = np.linalg.norm(d1 - d2) / np.linalg.norm(d1)
        assert err < 0.05, err
        assert np.linalg.norm(d1 - d1.mean(0)) / np.linalg.norm(d1) > 5 * err


def test_wks_shape_and_normalisation(sphere_ops):
    d = wks(sphere_ops.evals, sphere_ops.evecs, n_descr=20)
    assert d.shape == (sphere_ops.evecs.shape[0], 20)
    np.testing.assert_allclose(np.linalg.norm(d, axis=0), 1.0)
    assert (d >= 0).all()


def test_too_few_eigenvalues():
    with pytest.raises(ValueError):
        wks(np.array([0.0, 1.0]), np.ones((3, 2)))
