"""Property-based tests (hypothesis): mesh readers/writers round trips, correspondence
converters, metric bounds and symmetries. Small example counts keep them fast."""

from __future__ import annotations

import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from partialmatch.correspondence import Correspondence, read_map, write_map
from partialmatch.errors import MeshError
from partialmatch.io import read_mesh, write_mesh
from partialmatch.mesh import Mesh, MeshWarning, clean
from partialmatch.metrics import cumulative_curve, region_scores

SETTINGS = dict(max_examples=40, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


@st.composite
def raw_meshes(draw, max_verts: int = 25, max_faces: int = 40):
    """``(vertices (n, 3), faces (m, 3))``: coordinates k/8 (exact in float32 and in
    decimal), faces of three distinct vertices (they may still be collinear or repeat)."""
    n = draw(st.integers(3, max_verts))
    v = draw(arrays(np.int64, (n, 3), elements=st.integers(-256, 256))) / 8.0
    m = draw(st.integers(1, max_faces))
    faces = [draw(st.permutations(range(n)).map(lambda p: p[:3])) for _ in range(m)]
    return v, np.array(faces, dtype=np.int64)


def _read_or_error(fn):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshWarning)
        try:
            return fn()
        except MeshError as exc:
            return exc


def _export(path: Path, v, f, encoding=None):
    import trimesh

    kw = {} if encoding is None else {"encoding": encoding}
    trimesh.Trimesh(v, f, process=False).export(str(path), file_type=path.suffix[1:], **kw)


FORMATS = [("off", None), ("obj", None), ("ply", "ascii"), ("ply", "binary")]


@pytest.mark.parametrize("suffix, encoding", FORMATS, ids=["off", "obj", "ply-ascii", "ply-binary"])
@settings(**SETTINGS)
@given(mesh=raw_meshes())
def test_written_meshes_read_back_equal(suffix, encoding, mesh):
    """A mesh written as OFF/OBJ/PLY reads back as ``clean`` makes it from the arrays
    (same vertices, faces, vertex map), or both raise MeshError."""
    v, f = mesh
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / f"m.{suffix}"
        _export(p, v, f, encoding)
        got = _read_or_error(lambda: read_mesh(p))
    want = _read_or_error(lambda: clean(v, f))
    if isinstance(want, MeshError):
        assert isinstance(got, MeshError), got
        return
    assert not isinstance(got, MeshError), got
    np.testing.assert_array_equal(got.vertices, want.vertices)
    np.testing.assert_array_equal(got.faces, want.faces)
    vm_got = np.arange(got.n_verts) if got.vertex_map is None else got.vertex_map
    vm_want = np.arange(want.n_verts) if want.vertex_map is None else want.vertex_map
    if suffix != "obj":  # trimesh's OBJ writer drops unreferenced vertices (renumbering them)
        np.testing.assert_array_equal(vm_got, vm_want)
        assert got.n_original_vertices == len(v)


@settings(**SETTINGS)
@given(mesh=raw_meshes())
def test_write_mesh_roundtrip(mesh):
    """The project's own writer: read_mesh(write_mesh(m)) == m for a cleaned mesh."""
    v, f = mesh
    m = _read_or_error(lambda: clean(v, f))
    if isinstance(m, MeshError):
        return
    m = Mesh(m.vertices, m.faces)
    with tempfile.TemporaryDirectory() as tmp:
        for suffix in (".off", ".ply", ".obj"):
            path = write_mesh(Path(tmp) / f"m{suffix}", m)
            back = _read_or_error(lambda: read_mesh(path))
            assert not isinstance(back, MeshError), back
            np.testing.assert_array_equal(back.vertices, m.vertices)
            np.testing.assert_array_equal(back.faces, m.faces)


# ----------------------------------------------------------------------------- correspondences


@st.composite
def vertex_maps(draw):
    n_full = draw(st.integers(1, 50))
    idx = draw(arrays(np.int64, draw(st.integers(0, 40)), elements=st.integers(-1, n_full - 1)))
    return idx, n_full


@settings(**SETTINGS)
@given(vm=vertex_maps())
def test_vertex_indices_roundtrip(vm):
    idx, n_full = vm
    c = Correspondence.from_vertex_indices(idx, n_full)
    np.testing.assert_array_equal(c.nearest_vertex(), idx)
    np.testing.assert_array_equal(c.matched, idx >= 0)
    V = np.random.default_rng(0).standard_normal((n_full, 3))
    P = c.points(V)
    np.testing.assert_allclose(P[idx >= 0], V[idx[idx >= 0]])
    assert np.isnan(P[idx < 0]).all()


@settings(**SETTINGS)
@given(vm=vertex_maps())
def test_write_map_read_map_roundtrip(vm):
    idx, n_full = vm
    if len(idx) == 0:
        return  # an empty .map is an (empty-file) error by design
    with tempfile.TemporaryDirectory() as tmp:
        p = write_map(Path(tmp) / "x.map", Correspondence.from_vertex_indices(idx, n_full))
        back = read_map(p, n_full, n_part=len(idx))
        np.testing.assert_array_equal(back.nearest_vertex(), idx)
        write_map(p, idx)  # plain arrays too
        np.testing.assert_array_equal(read_map(p, n_full).nearest_vertex(), idx)


@settings(**SETTINGS)
@given(mesh=raw_meshes(), data=st.data())
def test_barycentric_points_and_restrict(mesh, data):
    """Surface points are the weighted sums of their triangle's vertices, and
    restricting onto the cleaned full mesh moves no point."""
    v, f = mesh
    full = _read_or_error(lambda: clean(v, f))
    if isinstance(full, MeshError):
        return
    n_p = data.draw(st.integers(1, 20))
    tri = data.draw(arrays(np.int64, n_p, elements=st.integers(-1, full.n_faces - 1)))
    w = data.draw(arrays(np.float64, (n_p, 3), elements=st.floats(0.01, 1.0)))
    w /= w.sum(1, keepdims=True)
    # in the ORIGINAL numbering: triangles of the file's faces as kept by cleaning
    faces_orig = full.faces if full.vertex_map is None else full.vertex_map[full.faces]
    c = Correspondence.from_barycentric(tri, w, faces_orig, len(v))
    P = c.points(v)
    ok = tri >= 0
    want = np.einsum("pk,pkd->pd", w[ok], v[faces_orig[tri[ok]]])
    np.testing.assert_allclose(P[ok], want)
    part = Mesh(np.zeros((n_p, 3)), np.zeros((0, 3), dtype=np.int64))
    r = c.restrict(part, full)
    assert r.n_full == full.n_verts
    np.testing.assert_array_equal(r.matched, ok)
    np.testing.assert_allclose(r.points(full.vertices)[ok], P[ok])


# ----------------------------------------------------------------------------- metrics


@st.composite
def region_pairs(draw):
    n = draw(st.integers(1, 60))
    pred = draw(arrays(np.bool_, n))
    gt = draw(arrays(np.bool_, n))
    areas = draw(arrays(np.float64, n, elements=st.floats(0.0, 10.0)))
    return pred, gt, areas


@settings(**SETTINGS)
@given(r=region_pairs())
def test_region_scores_bounds_and_symmetry(r):
    pred, gt, areas = r
    for a in (areas, None):
        s = region_scores(pred, gt, a)
        t = region_scores(gt, pred, a)
        assert all(0.0 <= s[k] <= 1.0 for k in ("precision", "recall", "iou"))
        assert s["iou"] <= min(s["precision"], s["recall"]) + 1e-12
        assert s["precision"] == pytest.approx(t["recall"]) and s["recall"] == pytest.approx(t["precision"])
        assert s["iou"] == pytest.approx(t["iou"])
        same = region_scores(pred, pred, a)
        assert same["iou"] == same["precision"] == same["recall"] == 1.0


@settings(**SETTINGS)
@given(values=arrays(np.float64, st.integers(0, 50), elements=st.floats(0.0, 1.0)))
def test_cumulative_curve_is_monotone(values):
    t, frac = cumulative_curve(values)
    assert np.all((frac >= 0) & (frac <= 1))
    assert np.all(np.diff(frac) <= 1e-12)
    if len(values):
        assert frac[0] == 1.0
