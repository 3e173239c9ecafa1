import time

import numpy as np
import pytest

from partialmatch.correspondence import (Correspondence, gt_region, point_triangle_distance, read_baryc_gt,
                                         read_map, read_vts, write_map)
from partialmatch.errors import CorrespondenceError
from partialmatch.mesh import clean, total_area, vertex_areas
from partialmatch.metrics import region_scores
from partialmatch.synthetic import icosphere, submesh

# a unit square of two triangles plus an unused vertex 4
SQ_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [5, 5, 5]], float)
SQ_F = np.array([[0, 1, 2], [0, 2, 3], [0, 0, 1]])      # last face degenerate -> removed


def _square():
    return clean(SQ_V, SQ_F, warn=False)


def test_vertex_match_conventions():
    c = Correspondence.from_vertex_indices(np.array([2, -1, 0]), n_full=3)
    np.testing.assert_array_equal(c.matched, [True, False, True])
    np.testing.assert_array_equal(c.nearest_vertex(), [2, -1, 0])
    np.testing.assert_array_equal(c.vertices[0], [2, 2, 2])
    np.testing.assert_array_equal(c.weights[0], [1, 0, 0])
    P = c.points(np.eye(3))
    np.testing.assert_array_equal(P[0], [0, 0, 1])
    assert np.isnan(P[1]).all()


def test_from_barycentric_points_exact():
    V = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [2, 2, 0]], float)
    F = np.array([[0, 1, 2], [1, 3, 2]])
    w = np.array([[0.5, 0.25, 0.25], [0.1, 0.2, 0.7], [0, 0, 0]])
    c = Correspondence.from_barycentric(np.array([0, 1, -1]), w, F, 4)
    P = c.points(V)
    np.testing.assert_allclose(P[0], [0.5, 0.5, 0])
    np.testing.assert_allclose(P[1], 0.1 * V[1] + 0.2 * V[3] + 0.7 * V[2])
    assert np.isnan(P[2]).all()
    np.testing.assert_array_equal(c.nearest_vertex(), [0, 2, -1])


def test_read_baryc_gt_is_one_based_into_original_faces(tmp_path):
    full = _square()
    assert full.original_faces is not None and full.vertex_map is not None
    p = tmp_path / "a.baryc_gt"
    p.write_text("1 1 0 0\n2 0 0.5 0.5\n3 0.2 0.3 0.5\n")
    c = read_baryc_gt(p, full, n_part=3)
    assert c.n_full == 5
    np.testing.assert_array_equal(c.vertices[1], [0, 2, 3])
    # the third row is on the degenerate original face (0, 0, 1)
    np.testing.assert_array_equal(c.vertices[2], [0, 0, 1])
    np.testing.assert_allclose(c.points(SQ_V)[1], [0.5, 1, 0])


@pytest.mark.parametrize("text, needle", [
    ("1 1 0\n", "columns"),
    ("1 a 0 0\n", "non-numeric"),
    ("4 1 0 0\n", "out of range"),
    ("0 1 0 0\n", "out of range"),
    ("1.5 1 0 0\n", "not an integer"),
    ("", "empty"),
])
def test_read_baryc_gt_errors(tmp_path, text, needle):
    p = tmp_path / "b.baryc_gt"
    p.write_text(text)
    with pytest.raises(CorrespondenceError, match=needle) as e:
        read_baryc_gt(p, _square())
    assert str(p) in str(e.value)


def test_read_map_zero_based_and_vts_one_based(tmp_path):
    p = tmp_path / "a.map"
    p.write_text("0\n3\n-1\n")
    c = read_map(p, n_full=4, n_part=3)
    np.testing.assert_array_equal(c.nearest_vertex(), [0, 3, -1])
    q = tmp_path / "a.vts"
    q.write_text("1\n4\n2\n")
    np.testing.assert_array_equal(read_vts(q, n_full=4).nearest_vertex(), [0, 3, 1])
    for path, fn, text, needle in [(p, read_map, "0\n4\n", "out of range"), (q, read_vts, "0\n", "out of range"),
                                   (p, read_map, "0 1\n", "columns"), (p, read_map, "x\n", "non-numeric")]:
        path.write_text(text)
        with pytest.raises(CorrespondenceError, match=needle):
            fn(path, n_full=4)
    p.write_text("0\n1\n")
    with pytest.raises(CorrespondenceError, match="3 vertices"):
        read_map(p, n_full=4, n_part=3)
    with pytest.raises(CorrespondenceError, match="no such file"):
        read_map(tmp_path / "none.map", 4)


def test_write_map_round_trip(tmp_path):
    c = Correspondence.from_vertex_indices(np.array([3, -1, 0, 2]), 5)
    p = write_map(tmp_path / "o" / "x.map", c)
    np.testing.assert_array_equal(read_map(p, 5).nearest_vertex(), [3, -1, 0, 2])
    write_map(p, np.array([1, 1]))
    np.testing.assert_array_equal(read_map(p, 5).nearest_vertex(), [1, 1])


def test_restrict_maps_rows_and_indices():
    full = _square()                                       # original 5 vertices, vertex 4 removed
    part = clean(np.array([[0, 0, 0], [9, 9, 9], [1, 0, 0], [0, 1, 0]], float),
                 np.array([[0, 2, 3]]), warn=False)      # original vertex 1 removed
    assert part.vertex_map.tolist() == [0, 2, 3]
    c = Correspondence(np.array([[2, 2, 2], [0, 0, 0], [4, 4, 4], [0, 1, 4]]),
                       np.array([[1, 0, 0], [1, 0, 0], [1, 0, 0], [0.5, 0.5, 0]]), 5)
    r = c.restrict(part, full)
    assert len(r) == 3 and r.n_full == 4
    np.testing.assert_array_equal(r.nearest_vertex(), [2, -1, 0])   # vertex 4 removed -> no match
    np.testing.assert_array_equal(r.vertices[2], [0, 1, 0])          # zero-weight removed vertex replaced
    with pytest.raises(CorrespondenceError):
        c.restrict(full, full)


def test_point_triangle_distance_regions():
    a, b, c = np.array([[0, 0, 0.]]), np.array([[1, 0, 0.]]), np.array([[0, 1, 0.]])
    pts = np.array([[0.2, 0.2, 3], [-1, -1, 0], [2, 0, 0], [0.5, -1, 0], [1, 1, 0]], float)
    n = len(pts)
    d = point_triangle_distance(pts, *(np.repeat(x, n, 0) for x in (a, b, c)))
    np.testing.assert_allclose(d, [3, np.sqrt(2), 1, 1, np.sqrt(0.5)])
    # degenerate triangle: distance to its segment
    d = point_triangle_distance(np.array([[0.5, 1, 0]]), a, b, b)
    np.testing.assert_allclose(d, [1.0])


@pytest.fixture(scope="module")
def hemisphere():
    full = icosphere(4)
    part = submesh(full, full.vertices[:, 2] > 0.1)
    corr = Correspondence.from_vertex_indices(part.vertex_map, full.n_verts)
    return full, part, corr


@pytest.mark.parametrize("method", ["geometric", "image"])
def test_gt_region_of_a_cut_is_its_vertex_set(hemisphere, method):
    full, part, corr = hemisphere
    region = gt_region(full, part, corr, method=method)
    truth = np.zeros(full.n_verts, bool)
    truth[part.vertex_map] = True
    a = vertex_areas(full.vertices, full.faces)
    s = region_scores(region, truth, a)
    assert s["iou"] > 0.99
    assert a[region].sum() / total_area(part) == pytest.approx(1.0, abs=0.05)


def test_gt_region_geometric_from_barycentric_points_covers_coarse_part():
    # a coarse partial shape whose vertices land on triangle interiors of a finer full shape
    full = icosphere(4)
    coarse = icosphere(2)
    part = submesh(coarse, coarse.vertices[:, 2] > 0.0)
    # correspondence: nearest full triangle, barycentric by projection of the vertex
    from scipy.spatial import cKDTree
    cen = full.vertices[full.faces].mean(1)
    tri = cKDTree(cen).query(part.vertices)[1]
    corr = Correspondence.from_barycentric(tri, np.full((part.n_verts, 3), 1 / 3), full.faces, full.n_verts)
    geo = gt_region(full, part, corr)
    img = gt_region(full, part, corr, method="image")
    a = vertex_areas(full.vertices, full.faces)
    assert a[geo].sum() / total_area(part) == pytest.approx(1.0, abs=0.1)
    assert a[img].sum() / total_area(part) < 0.5          # the image of a coarse shape is sparse
    # the covered region is the cap the coarse part spans, nothing below it
    assert full.vertices[geo, 2].min() > part.vertices[:, 2].min() - 0.1


def test_gt_region_is_fast():
    full = icosphere(5)                 # 10242 vertices
    part = submesh(full, full.vertices[:, 0] > -0.2)
    corr = Correspondence.from_vertex_indices(part.vertex_map, full.n_verts)
    t = time.perf_counter()
    gt_region(full, part, corr)
    assert time.perf_counter() - t < 1.0


def test_gt_region_checks_sizes(hemisphere):
    full, part, corr = hemisphere
    with pytest.raises(ValueError, match="restrict"):
        gt_region(full, full, corr)
