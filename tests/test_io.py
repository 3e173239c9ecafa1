import warnings

import numpy as np
import pytest

from partialmatch.errors import MeshError
from partialmatch.io import read_arrays, read_mesh, write_mesh
from partialmatch.mesh import MeshWarning, clean
from partialmatch.synthetic import icosphere

TET_V = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n"
TET_F = "3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n"


def _write(tmp_path, name, text, newline="\n"):
    p = tmp_path / name
    p.write_bytes(text.replace("\n", newline).encode())
    return p


@pytest.mark.parametrize("suffix", [".off", ".ply", ".obj"])
def test_round_trip(tmp_path, suffix):
    m = icosphere(2)
    p = write_mesh(tmp_path / f"s{suffix}", m)
    r = read_mesh(p)
    np.testing.assert_allclose(r.vertices, m.vertices, atol=1e-6)
    np.testing.assert_array_equal(r.faces, m.faces)
    assert r.vertex_map is None and r.problems == ()


@pytest.mark.parametrize("newline", ["\n", "\r\n"])
@pytest.mark.parametrize("header", ["OFF\n4 4 0\n", "OFF 4 4 0\n"])
def test_off_variants(tmp_path, newline, header):
    p = _write(tmp_path, "t.off", header + TET_V + TET_F, newline)
    m = read_mesh(p)
    assert (m.n_verts, m.n_faces) == (4, 4)
    np.testing.assert_array_equal(m.faces[0], [0, 2, 1])


@pytest.mark.parametrize("text, needle", [
    ("", "empty"),
    ("OFF\n4 4 0\n" + TET_V + "3 0 1 2\n", "truncated"),
    ("OFF\n4 4 0\n0 0 0\n1 0 0\n", "truncated"),
    ("OFF\n4 4 0\n0 0 0\n1 x 0\n0 1 0\n0 0 1\n" + TET_F, "non-numeric"),
    ("OFF\n4 4 0\n0 0 0\n1 nan 0\n0 1 0\n0 0 1\n" + TET_F, "NaN"),
    ("OFF\n4 4 0\n" + TET_V + "3 0 1 7\n3 0 1 3\n3 0 3 2\n3 1 2 3\n", "out of range"),
    ("OFF\n4 4 0\n" + TET_V + "3 0 -1 2\n3 0 1 3\n3 0 3 2\n3 1 2 3\n", "negative"),
])
def test_bad_off_files_raise_mesh_error_naming_the_file(tmp_path, text, needle):
    p = _write(tmp_path, "bad.off", text)
    with pytest.raises(MeshError) as e:
        read_mesh(p)
    assert needle.lower() in str(e.value).lower()
    assert str(p) in str(e.value)


def test_missing_file_and_unknown_suffix(tmp_path):
    with pytest.raises(MeshError, match="no such file") as e:
        read_mesh(tmp_path / "nope.off")
    assert "nope.off" in str(e.value)
    p = _write(tmp_path, "x.stl", "solid")
    with pytest.raises(MeshError, match="unsupported") as e:
        read_arrays(p)
    assert str(p) in str(e.value)


def test_clean_removes_bad_faces_and_unused_vertices():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [9, 9, 9], [1, 1, 0], [2, 2, 0]], float)
    F = np.array([[0, 1, 2],      # good
                  [2, 1, 0],      # duplicate of face 0 (same vertex set)
                  [1, 4, 2],      # good
                  [1, 1, 2],      # repeated vertex
                  [0, 4, 5]])     # zero area (collinear)
    m = clean(V, F, warn=False)
    # vertex 3 is unused, vertex 5 only in the degenerate face
    np.testing.assert_array_equal(m.vertex_map, [0, 1, 2, 4])
    assert m.n_faces == 2 and m.n_original_vertices == 6
    np.testing.assert_allclose(m.vertices, V[m.vertex_map])
    np.testing.assert_array_equal(m.vertex_map[m.faces], F[[0, 2]])
    # to_original / original_to_current round trip
    vals = np.arange(m.n_verts) + 10
    back = m.to_original(vals, fill=-1)
    np.testing.assert_array_equal(back, [10, 11, 12, -1, 13, -1])
    inv = m.original_to_current()
    np.testing.assert_array_equal(inv, [0, 1, 2, -1, 3, -1])
    np.testing.assert_array_equal(back[m.vertex_map], vals)
    assert any("duplicate" in s for s in m.problems) and any("unreferenced" in s for s in m.problems)
    np.testing.assert_array_equal(m.original_faces, F)


def test_read_mesh_cleans_and_keeps_original_faces(tmp_path):
    text = "OFF\n5 3 0\n" + TET_V + "5 5 5\n3 0 2 1\n3 1 2 0\n3 0 1 3\n"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshWarning)
        m = read_mesh(_write(tmp_path, "d.off", text))
    assert m.n_faces == 2 and m.n_verts == 4 and m.original_faces.shape == (3, 3)
