"""DiffusionNet (partialmatch.layers) and its gradient operators (partialmatch.geometry)."""

import numpy as np
import pytest
import torch

from partialmatch.geometry import gradient_operators, tangent_frames
from partialmatch.layers import DiffusionNet, DiffusionNetConfig, MeshTensors, input_features
from partialmatch.mesh import Mesh, normalize_area
from partialmatch.synthetic import grid, icosphere


def bumpy(subdivisions: int = 3) -> Mesh:
    """An asymmetric bumpy ellipsoid of area 1 (no eigenvalue multiplicities)."""
    m = icosphere(subdivisions)
    v = m.vertices
    r = 1 + 0.15 * np.sin(3 * v[:, 0] + 1) * np.cos(2 * v[:, 1]) + 0.1 * v[:, 2] ** 3
    v = v * r[:, None] * np.array([1.4, 1.0, 0.7])
    return normalize_area(m.with_vertices(v))[0]


def subdivided(mesh: Mesh) -> Mesh:
    """Midpoint subdivision (same surface); the original vertices keep their indices."""
    import trimesh

    v, f = trimesh.remesh.subdivide(mesh.vertices, mesh.faces)
    return Mesh(v, f, name=mesh.name + "-sub")


def _net(cfg: DiffusionNetConfig, seed: int = 0) -> DiffusionNet:
    torch.manual_seed(seed)
    net = DiffusionNet(cfg)
    with torch.no_grad():  # non-trivial diffusion times (area-1 shapes: λ up to ~1e3)
        for b in net.blocks:
            b.diffusion.time.uniform_(1e-3, 2e-2)
    return net.eval()


def test_gradient_exact_on_linear_functions():
    m = grid(8)
    g = gradient_operators(m)
    f = 2.0 * m.vertices[:, 0] - 3.0 * m.vertices[:, 1]
    vec = (g.grad_x @ f)[:, None] * g.frames[:, 0] + (g.grad_y @ f)[:, None] * g.frames[:, 1]
    np.testing.assert_allclose(vec, np.tile([2.0, -3.0, 0.0], (m.n_verts, 1)), atol=1e-3)


def test_tangent_frames_orthonormal():
    m = bumpy(2)
    fr = tangent_frames(m)
    np.testing.assert_allclose(np.einsum("nij,nkj->nik", fr, fr), np.tile(np.eye(3), (m.n_verts, 1, 1)), atol=1e-10)
    # normals point outwards on a star-shaped closed surface
    assert (np.einsum("ni,ni->n", fr[:, 2], m.vertices - m.vertices.mean(0)) > 0).mean() > 0.99


def test_output_shape_and_config():
    m = bumpy(2)
    mt = MeshTensors.from_mesh(m, k=16)
    cfg = DiffusionNetConfig(width=8, n_blocks=2, out_channels=5, k_eig=16)
    out = _net(cfg).features(mt)
    assert out.shape == (m.n_verts, 5)
    assert torch.isfinite(out).all()
    assert DiffusionNetConfig.from_dict(cfg.to_dict()) == cfg


@pytest.mark.parametrize("kind", ["hks", "wks"])
def test_spectral_inputs(kind):
    m = bumpy(2)
    mt = MeshTensors.from_mesh(m, k=16)
    cfg = DiffusionNetConfig(in_kind=kind, width=8, n_blocks=1, out_channels=4, k_eig=16, n_hks=6, n_wks=10)
    x = input_features(mt, cfg)
    assert x.shape == (m.n_verts, 6 if kind == "hks" else 10)
    assert _net(cfg).features(mt).shape == (m.n_verts, 4)


def test_permutation_equivariance():
    """Renumbering the vertices (operators recomputed from scratch) renumbers the features."""
    m = bumpy(2)
    perm = np.random.default_rng(1).permutation(m.n_verts)
    inv = np.argsort(perm)
    mp = Mesh(m.vertices[perm], inv[m.faces], name="perm")
    cfg = DiffusionNetConfig(width=16, n_blocks=2, out_channels=8, k_eig=24)
    net = _net(cfg)
    with torch.no_grad():
        a = net.features(MeshTensors.from_mesh(m, k=24, cache=False))
        b = net.features(MeshTensors.from_mesh(mp, k=24, cache=False))
    np.testing.assert_allclose(b.numpy(), a.numpy()[perm], atol=1e-4 * float(a.abs().max()))


def test_rotation_of_frames_does_not_matter():
    """Gradient features are invariant to rotating each vertex's tangent frame."""
    from partialmatch.layers import GradientFeatures

    torch.manual_seed(0)
    gf = GradientFeatures(6)
    gx, gy = torch.randn(50, 6), torch.randn(50, 6)
    th = torch.rand(50, 1) * 6.28
    rx, ry = torch.cos(th) * gx - torch.sin(th) * gy, torch.sin(th) * gx + torch.cos(th) * gy
    torch.testing.assert_close(gf(rx, ry), gf(gx, gy), atol=1e-5, rtol=1e-5)


def test_discretisation_agnostic():
    """Same surface, 4x the vertices: features at the shared vertices nearly agree
    (much closer than features of a different shape)."""
    m = bumpy(3)
    s = subdivided(m)
    assert np.allclose(s.vertices[: m.n_verts], m.vertices)
    cfg = DiffusionNetConfig(width=16, n_blocks=2, out_channels=8, k_eig=32)
    net = _net(cfg)
    with torch.no_grad():
        a = net.features(MeshTensors.from_mesh(m, k=32)).numpy()
        b = net.features(MeshTensors.from_mesh(s, k=32)).numpy()[: m.n_verts]
        other = bumpy(3).with_vertices(m.vertices * np.array([1.0, 1.3, 0.8]))
        c = net.features(MeshTensors.from_mesh(other, k=32)).numpy()
    rel = np.linalg.norm(a - b) / np.linalg.norm(a - a.mean(0))
    rel_other = np.linalg.norm(a - c) / np.linalg.norm(a - a.mean(0))
    assert rel < 0.02, rel
    assert rel < 0.5 * rel_other


def test_gradient_operators_cached():
    import os
    from pathlib import Path

    from partialmatch.geometry import get_gradient_operators

    m = bumpy(1)
    a = get_gradient_operators(m)  # computes and stores (per-test cache from conftest)
    b = get_gradient_operators(m)  # loads
    c = get_gradient_operators(m, cache=False)
    for g in (b, c):
        np.testing.assert_allclose(g.frames, a.frames)
        assert abs(g.grad_x - a.grad_x).max() < 1e-12 and abs(g.grad_y - a.grad_y).max() < 1e-12
    assert list(Path(os.environ["PARTIALMATCH_CACHE"]).glob("gradients-*.npz"))


def test_byte_dropout_is_unbiased_and_off_in_eval():
    from partialmatch.layers import ByteDropout

    torch.manual_seed(0)
    d = ByteDropout(0.25)
    x = torch.ones(400, 500)
    y = d.train()(x)
    kept = (y != 0).float().mean().item()
    assert abs(kept - 0.75) < 0.01
    assert abs(y.mean().item() - 1.0) < 0.02          # inverted scaling keeps the expectation
    assert torch.equal(d.eval()(x), x)
    with pytest.raises(ValueError):
        ByteDropout(1.0)


def test_diffusion_times_train_from_zero():
    """Times start at 0; a step of the optimiser must move them (a clamp inside the graph
    has zero gradient there, which left every shipped model before this test at t = 0)."""
    from partialmatch.layers import LearnedDiffusion

    m = bumpy(2)
    mt = MeshTensors.from_mesh(m, k=16)
    layer = LearnedDiffusion(4)
    x = torch.from_numpy(np.random.default_rng(0).standard_normal((m.n_verts, 4))).float()
    opt = torch.optim.SGD(layer.parameters(), lr=1e-4)
    for _ in range(3):
        opt.zero_grad()
        (layer(x, mt) ** 2).sum().backward()   # smoothing lowers the energy: every time should grow
        opt.step()
    assert torch.all(layer.time > 1e-6)
    # and the layer diffuses: more energy removed than by the band limit alone
    band = LearnedDiffusion(4)(x, mt)
    assert (layer(x, mt) ** 2).sum() < (band ** 2).sum()
