import numpy as np
import pytest

from partialmatch.mesh import (MeshWarning, clean, n_boundary_loops, normalize_pair, total_area,
                               vertex_components, non_manifold_edges, boundary_vertices)
from partialmatch.synthetic import grid, icosphere, merge, submesh


def _annulus():
    g = grid(10)
    c = np.abs(g.vertices[:, :2] - 0.5).max(axis=1)
    return submesh(g, c > 0.2)


def test_components():
    k, labels = vertex_components(merge(icosphere(1), icosphere(1)))
    assert k == 2 and len(np.unique(labels)) == 2
    assert vertex_components(icosphere(2))[0] == 1


def test_boundary_loops():
    assert n_boundary_loops(grid(5)) == 1
    assert n_boundary_loops(icosphere(2)) == 0
    assert n_boundary_loops(_annulus()) == 2
    assert boundary_vertices(grid(5)).sum() == 4 * 5


def test_non_manifold_mesh_warns_but_is_usable():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    F = np.array([[0, 1, 2], [0, 3, 1], [0, 1, 4]])     # edge (0, 1) in three faces
    with pytest.warns(MeshWarning, match="non-manifold"):
        m = clean(V, F, name="nm")
    assert len(non_manifold_edges(m.faces)) == 1
    assert m.n_faces == 3 and total_area(m) == pytest.approx(1.5)


def test_normalize_pair_gives_unit_area_and_inverts():
    full = icosphere(2, radius=3.0).with_vertices(icosphere(2, radius=3.0).vertices + 5.0)
    part = submesh(full, full.vertices[:, 2] > 5.0)
    fn, pn, norm = normalize_pair(full, part)
    assert total_area(fn) == pytest.approx(1.0)
    np.testing.assert_allclose(fn.vertices.mean(0), 0, atol=1e-9)
    assert total_area(pn) / total_area(fn) == pytest.approx(total_area(part) / total_area(full))
    np.testing.assert_allclose(norm.invert(pn.vertices), part.vertices, atol=1e-12)
    np.testing.assert_array_equal(pn.faces, part.faces)


def test_decimate_keeps_the_surface_and_takes_read_only_arrays():
    """A mesh's arrays may be read-only (features kept for later pairs, a library's
    cache); fast-simplification takes only writable ones, so decimate copies them."""
    from partialmatch.mesh import decimate, total_area
    from partialmatch.synthetic import icosphere

    m = icosphere(4)
    m.vertices.flags.writeable = False
    m.faces.flags.writeable = False
    d = decimate(m, 642)
    assert 600 <= d.n_verts <= 700 and d is not m
    assert abs(total_area(d) / total_area(m) - 1) < 0.02
    assert np.allclose(np.linalg.norm(d.vertices, axis=1), 1.0, atol=0.02)   # still on the unit sphere
    assert decimate(m, m.n_verts) is m


@pytest.mark.parametrize("axis", ["x", "y", "z", "-x", "-y", "-z", "+y", 1])
def test_rotation_onto_takes_each_axis_onto_z(axis):
    """The shortest rotation onto z is a proper rotation that takes the axis there; a
    quarter turn for the axes across, a half turn for -z, the identity for z."""
    from partialmatch.mesh import axis_vector, rotation_onto

    a = axis_vector(axis)
    R = rotation_onto(a, np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R @ a, [0, 0, 1], atol=1e-12)
    angle = np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))
    assert angle == pytest.approx({1.0: 0.0, 0.0: 90.0, -1.0: 180.0}[float(a[2])], abs=1e-6)


def test_rotation_onto_y_up_faces_minus_y():
    """y up onto z up is the quarter turn about x: what faced +z (FAUST, SMPL) faces -y."""
    from partialmatch.mesh import axis_vector, rotation_onto

    R = rotation_onto(axis_vector("y"), axis_vector("z"))
    np.testing.assert_allclose(R, [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-12)
    np.testing.assert_allclose(R @ [0, 0, 1], [0, -1, 0], atol=1e-12)


@pytest.mark.parametrize("bad", ["w", "--y", "+-x", "", 3, "yz"])
def test_axis_vector_refuses_what_is_no_axis(bad):
    from partialmatch.mesh import axis_vector

    with pytest.raises(ValueError, match="an axis is one of"):
        axis_vector(bad)
