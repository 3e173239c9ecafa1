"""Robustness: bad input gets a one-line error naming the file (API and CLI), hard
input still works, and nothing is lost (atomic outputs, shared caches, resumable
benchmarks). See docs/robustness.md."""

from __future__ import annotations

import json
import multiprocessing as mp
import re
import subprocess
import sys
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest

from partialmatch.cache import Cache
from partialmatch.cli import main
from partialmatch.correspondence import Correspondence, read_map, read_vts, write_map
from partialmatch.errors import CheckpointError, CorrespondenceError, MeshError
from partialmatch.geometry import compute_operators, get_operators
from partialmatch.io import read_mesh, write_mesh
from partialmatch.mesh import Mesh, MeshWarning, edge_counts, n_boundary_loops, non_manifold_edges, normalize_area
from partialmatch.synthetic import grid, icosphere, merge, random_rotation
from scripts import load_benchmark

# ----------------------------------------------------------------------------- writers of (bad) files

TET_V = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def _fmt(x) -> str:
    return x if isinstance(x, str) else repr(float(x))


def off_text(v, f, nv=None, nf=None) -> bytes:
    lines = ["OFF", f"{len(v) if nv is None else nv} {len(f) if nf is None else nf} 0"]
    lines += [" ".join(_fmt(x) for x in row) for row in v]
    lines += ["3 " + " ".join(str(i) for i in row) for row in f]
    return ("\n".join(lines) + "\n").encode()


def ply_ascii(v, f, nv=None, nf=None) -> bytes:
    head = ["ply", "format ascii 1.0", f"element vertex {len(v) if nv is None else nv}", "property float x",
            "property float y", "property float z", f"element face {len(f) if nf is None else nf}",
            "property list uchar int vertex_indices", "end_header"]
    lines = head + [" ".join(_fmt(x) for x in row) for row in v] + ["3 " + " ".join(str(i) for i in row) for row in f]
    return ("\n".join(lines) + "\n").encode()


def ply_binary(v, f, nv=None, nf=None) -> bytes:
    head = ply_ascii(np.zeros((0, 3)), np.zeros((0, 3), int), len(v) if nv is None else nv,
                     len(f) if nf is None else nf).decode().replace("format ascii", "format binary_little_endian")
    faces = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    faces["n"], faces["i"] = 3, np.asarray(f)
    return head.encode() + np.asarray(v, dtype="<f4").tobytes() + faces.tobytes()


def obj_text(v, f) -> bytes:
    lines = ["v " + " ".join(_fmt(x) for x in row) for row in v]
    lines += ["f " + " ".join(str(i + 1 if isinstance(i, (int, np.integer)) and i >= 0 else i) for i in row)
              for row in f]
    return ("\n".join(lines) + "\n").encode()


WRITERS = {"off": (".off", off_text), "ply": (".ply", ply_ascii), "plyb": (".ply", ply_binary),
           "obj": (".obj", obj_text)}


def _nan_v():
    v = TET_V.copy()
    v[2, 1] = np.nan
    return v


def _inf_v():
    v = TET_V.copy()
    v[1, 0] = np.inf
    return v


def _bad_token(data: bytes, fmt: str) -> bytes:
    """Replace the second coordinate of the first vertex by a word."""
    lines = data.split(b"\n")
    i = {"off": 2, "ply": 9, "obj": 0}[fmt]
    t = lines[i].split()
    t[-2] = b"abc"
    lines[i] = b" ".join(t)
    return b"\n".join(lines)


def _truncated(data: bytes, fmt: str) -> bytes:
    return data[:-3] if fmt == "obj" else data[: len(data) * 2 // 3]


# (case, formats, builder(fmt) -> bytes, pattern the message must match)
BAD_CASES = [
    ("empty", "off ply plyb obj", lambda fmt: b"", r"empty"),
    ("truncated", "off ply plyb obj", lambda fmt: _truncated(WRITERS[fmt][1](TET_V, TET_F), fmt),
     r"truncat|vertices, expected|coordinates, expected"),
    ("header_more", "off ply plyb", lambda fmt: WRITERS[fmt][1](TET_V, TET_F, nv=7), r"truncat|header"),
    ("header_fewer", "off ply plyb", lambda fmt: WRITERS[fmt][1](TET_V, TET_F, nf=2), r"disagree"),
    ("header_fewer_vertices", "off ply", lambda fmt: WRITERS[fmt][1](TET_V, TET_F, nv=3), r"disagree"),
    ("header_huge", "off ply plyb", lambda fmt: WRITERS[fmt][1](TET_V, TET_F, nv=10 ** 12), r"truncat"),
    ("non_numeric", "off ply obj", lambda fmt: _bad_token(WRITERS[fmt][1](TET_V, TET_F), fmt), r"non-numeric"),
    ("nan", "off ply plyb obj", lambda fmt: WRITERS[fmt][1](_nan_v(), TET_F), r"NaN or infinite"),
    ("inf", "off ply plyb obj", lambda fmt: WRITERS[fmt][1](_inf_v(), TET_F), r"NaN or infinite"),
    ("index_out_of_range", "off ply plyb obj",
     lambda fmt: WRITERS[fmt][1](TET_V, np.vstack([TET_F, [[0, 1, 9]]])), r"out of range"),
    ("index_negative", "off ply plyb obj",
     lambda fmt: WRITERS[fmt][1](TET_V, np.vstack([TET_F, [[0, -9, 1]]])), r"negative|before the first"),
    ("all_faces_degenerate", "off ply plyb obj",
     lambda fmt: WRITERS[fmt][1](TET_V, [[0, 1, 1], [2, 2, 3], [3, 3, 3]]), r"no valid faces"),
    ("all_faces_zero_area", "off ply plyb obj",
     lambda fmt: WRITERS[fmt][1](np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]), [[0, 1, 2], [1, 2, 3]]),
     r"no valid faces"),
]
BAD_PARAMS = [pytest.param(case, fmt, build, pat, id=f"{case}-{fmt}")
              for case, fmts, build, pat in BAD_CASES for fmt in fmts.split()]


def _write_bad(tmp_path: Path, case: str, fmt: str, build) -> Path:
    p = tmp_path / f"{case}_{fmt}{WRITERS[fmt][0]}"
    p.write_bytes(build(fmt))
    return p


def _assert_one_line_error(rc: int, err: str, path: Path) -> str:
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(path) in lines[0]
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("case, fmt, build, pattern", BAD_PARAMS)
def test_bad_mesh_api_error(tmp_path, case, fmt, build, pattern):
    """read_mesh raises MeshError: one line, names the file, says what is wrong."""
    p = _write_bad(tmp_path, case, fmt, build)
    tracemalloc.start()
    t = time.perf_counter()
    try:
        with pytest.raises(MeshError) as ei:
            read_mesh(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    msg = str(ei.value)
    assert "\n" not in msg and str(p) in msg
    assert re.search(pattern, msg), msg
    assert time.perf_counter() - t < 10
    assert peak < 50 * 2 ** 20, f"{peak / 2 ** 20:.0f} MiB allocated for a {p.stat().st_size}-byte file"


@pytest.mark.parametrize("case, fmt, build, pattern", BAD_PARAMS)
def test_bad_mesh_cli_info(tmp_path, capsys, case, fmt, build, pattern):
    """`partialmatch info BAD` -> exit 2, one line on stderr naming the file, no traceback."""
    p = _write_bad(tmp_path, case, fmt, build)
    rc = main(["info", str(p)])
    _assert_one_line_error(rc, capsys.readouterr().err, p)


def test_bad_mesh_cli_match_subprocess(tmp_path):
    """The real process: `python -m partialmatch match` exits 2 with one stderr line."""
    good = tmp_path / "full.off"
    write_mesh(good, icosphere(2))
    bad = _write_bad(tmp_path, "nan", "obj", BAD_CASES[6][2])
    r = subprocess.run([sys.executable, "-m", "partialmatch", "match", str(good), str(bad), "--features", "wks"],
                       capture_output=True, text=True, timeout=120)
    _assert_one_line_error(r.returncode, r.stderr, bad)


def test_missing_folder_and_suffix(tmp_path, capsys):
    for p in (tmp_path / "nope.off", tmp_path, tmp_path / "mesh.stl"):
        if p.suffix == ".stl":
            p.write_text("solid x\n")
        with pytest.raises(MeshError, match=re.escape(str(p))):
            read_mesh(p)
        _assert_one_line_error(main(["info", str(p)]), capsys.readouterr().err, p)


def test_some_degenerate_faces_are_removed(tmp_path):
    """Faces with a repeated vertex, zero area or duplicates go; the rest is kept."""
    f = np.vstack([TET_F, [[0, 1, 1]], [[3, 3, 2]], TET_F[:1]])
    for fmt, (suffix, writer) in WRITERS.items():
        p = tmp_path / f"tet_{fmt}{suffix}"
        p.write_bytes(writer(TET_V, f))
        m = read_mesh(p)
        assert m.n_faces == 4 and m.n_verts == 4
        assert any("repeated vertex" in s for s in m.problems)
        assert any("duplicate" in s for s in m.problems)


def test_huge_coordinates_are_rejected(tmp_path):
    p = tmp_path / "huge.off"
    p.write_bytes(off_text(TET_V * 1e200, TET_F))
    with pytest.raises(MeshError, match="too large"):
        read_mesh(p)


# ----------------------------------------------------------------------------- correspondences, eigenpairs, checkpoints


@pytest.mark.parametrize("reader, base", [(read_map, 0), (read_vts, 1)])
def test_correspondence_length_mismatch(tmp_path, capsys, reader, base):
    p = tmp_path / f"corr.{reader.__name__[5:]}"
    p.write_text("\n".join(str(i + base) for i in range(5)) + "\n")
    assert len(reader(p, n_full=10, n_part=5)) == 5
    with pytest.raises(CorrespondenceError) as ei:
        reader(p, n_full=10, n_part=7)
    assert str(p) in str(ei.value) and "\n" not in str(ei.value) and "5 rows" in str(ei.value)
    with pytest.raises(CorrespondenceError, match="out of range"):
        reader(p, n_full=3)
    p.write_text("1\n2\nx\n")
    with pytest.raises(CorrespondenceError, match="non-numeric"):
        reader(p, n_full=10)
    p.write_text("")
    with pytest.raises(CorrespondenceError, match="empty"):
        reader(p, n_full=10)


def test_correspondence_restrict_length_mismatch():
    full, part = icosphere(1), icosphere(0)
    corr = Correspondence.from_vertex_indices(np.arange(5), full.n_verts)
    with pytest.raises(CorrespondenceError, match="5 rows"):
        corr.restrict(part, full)


def test_too_few_vertices_for_eigenpairs():
    with pytest.raises(MeshError, match="12 vertices"):
        get_operators(icosphere(0), k=20)
    with pytest.raises(MeshError, match="interior vertices"):
        compute_operators(grid(4), k=10, boundary="dirichlet")


def test_too_few_vertices_cli_match(tmp_path, capsys):
    full, part = tmp_path / "full.off", tmp_path / "tiny.ply"
    write_mesh(full, icosphere(2))
    write_mesh(part, icosphere(0))  # 12 vertices, WKS asks for 100 eigenpairs
    line = _assert_one_line_error(main(["match", str(full), str(part), "--features", "wks"]),
                                  capsys.readouterr().err, part)
    assert "12 vertices" in line


def _garbage_checkpoints(tmp_path: Path) -> list[Path]:
    import torch

    out = []
    p = tmp_path / "garbage.pt"
    p.write_bytes(b"this is not a checkpoint\n" * 20)
    out.append(p)
    p = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, p)
    out.append(p)
    p = tmp_path / "truncated.pt"
    torch.save({"format": "x", "w": torch.zeros(1000)}, tmp_path / "full.pt")
    p.write_bytes((tmp_path / "full.pt").read_bytes()[:500])
    out.append(p)
    p = tmp_path / "empty.pt"
    p.write_bytes(b"")
    out.append(p)
    out.append(tmp_path / "missing.pt")
    return out


def test_corrupt_checkpoint_api(tmp_path):
    from partialmatch.matching import NetworkFeatures

    for p in _garbage_checkpoints(tmp_path):
        with pytest.raises(CheckpointError) as ei:
            NetworkFeatures(p)
        assert str(p) in str(ei.value)


def test_bench_fold_models_only_where_there_are_folds(capsys):
    """`--fold-models` chooses among fold models; on a data set without folds it is refused."""
    rc = main(["bench", "pfarm", "--fold-models", "cuts", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--fold-models" in err[0]


def test_bench_pairs_file_runs_only_the_named_pairs(tmp_path, monkeypatch, capsys):
    """`bench DATASET --pairs FILE` runs the pairs FILE names (in the data set's order);
    a name the data set lacks is a one-line error naming it (exit code 2)."""
    import partialmatch.datasets.synthetic as syn

    real_make = syn.make_pair
    monkeypatch.setattr(syn, "make_pair", lambda pose, cut: real_make(pose, cut, subdivisions=3))
    names = tmp_path / "names.txt"
    names.write_text("# one pair\narticulated_pose2_cut0\n")
    out = tmp_path / "b.json"
    rc = main(["bench", "synthetic", "--pairs", str(names), "--methods", "wks+lbo", "--quiet", "--json", str(out)])
    assert rc == 0
    assert [r["name"] for r in json.loads(out.read_text())["pairs"]] == ["articulated_pose2_cut0"]
    capsys.readouterr()
    names.write_text("articulated_pose2_cut0\nno_such_pair\n")
    rc = main(["bench", "synthetic", "--pairs", str(names), "--methods", "wks+lbo", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "no_such_pair" in err[0]


def test_bench_spread_rounds_must_be_positive(capsys):
    rc = main(["bench", "pfarm", "--spread-rounds", "0", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--spread-rounds" in err[0]


def test_corrupt_checkpoint_cli(tmp_path, capsys):
    mesh = tmp_path / "full.off"
    write_mesh(mesh, icosphere(2))
    for p in _garbage_checkpoints(tmp_path):
        rc = main(["match", str(mesh), str(mesh), "--checkpoint", str(p)])
        _assert_one_line_error(rc, capsys.readouterr().err, p)


# ----------------------------------------------------------------------------- reported, not errors


def _small_matcher(**kw):
    from partialmatch.fields import FieldConfig
    from partialmatch.matching import PartialMatcher, WKSFeatures

    return PartialMatcher(WKSFeatures(n_descr=20, k=30), field=FieldConfig(steps=20, batch=None), **kw)


def test_part_larger_than_full_is_a_note():
    full = icosphere(2)
    part = full.with_vertices(full.vertices * 1.5)  # 2.25x the area
    res = _small_matcher().match(full, part)
    assert any("area" in n and "full shape" in n for n in res.notes), res.notes
    assert res.region.shape == (full.n_verts,) and res.region.any()
    assert res.target_area == pytest.approx(1.0)


def _cap_of_sphere():
    """A sphere, a cap of it, the sphere's vertex areas and the cap's area."""
    from partialmatch.mesh import total_area, vertex_areas
    from partialmatch.synthetic import submesh

    full = icosphere(3)
    part = submesh(full, full.vertices[:, 2] > 0.3)
    return full, part, vertex_areas(full.vertices, full.faces), total_area(part)


def _field_region_matcher(**kw):
    """:func:`_small_matcher` with the field's own region (no cut to the map's image)."""
    return _small_matcher(region_image=None, **kw)


def test_region_scale_sets_the_region_area():
    """The region covers region_scale × the part's area (within one vertex), at most the
    whole shape, and a larger scale only adds vertices to the same fit's region."""
    full, part, areas, target = _cap_of_sphere()
    regions = {}
    for scale in (1.0, 1.5):
        res = _field_region_matcher(region_scale=scale).match(full, part, normalize=False)
        want = scale * target
        assert want <= areas[res.region].sum() < want + areas.max()
        regions[scale] = res.region
    assert regions[1.5][regions[1.0]].all()
    assert _field_region_matcher(region_scale=10.0).match(full, part, normalize=False).region.all()
    with pytest.raises(ValueError, match="region_scale"):
        _field_region_matcher(region_scale=0.0)


def test_region_bounds_hold_the_fields_level_set():
    """With bounds (low, high) the region is the field's level set h(f) >= 1/2 when its
    area lies between low and high times the part's area, else grown or shrunk to the
    nearer bound; equal bounds give the fixed scale's region."""
    full, part, areas, target = _cap_of_sphere()
    wide = _field_region_matcher(region_scale=(0.01, 100.0)).match(full, part, normalize=False)
    np.testing.assert_array_equal(wide.region, wide.probabilities >= 0.5)
    level = areas[wide.region].sum() / target
    assert level > 0
    for lo, hi in ((0.5 * level, 0.8 * level), (1.2 * level, 2.0 * level)):
        res = _field_region_matcher(region_scale=(lo, hi)).match(full, part, normalize=False)
        want = (hi if hi < level else lo) * target
        assert want <= areas[res.region].sum() < want + areas.max()
    fixed = _field_region_matcher(region_scale=1.3).match(full, part, normalize=False)
    np.testing.assert_array_equal(fixed.region, _field_region_matcher(region_scale=(1.3, 1.3)).match(
        full, part, normalize=False).region)


def test_no_anchors_is_a_note():
    from partialmatch.anchors import AnchorConfig

    full = icosphere(2)
    for cfg in (AnchorConfig(rule="softmax", c=1e3),   # no softmax mass reaches c
                AnchorConfig(rule="mnn", min_anchors=10 ** 6)):  # never enough mutual nearest neighbours
        res = _small_matcher(anchors=cfg).match(full, full)
        assert any("anchors" in n or "nearest neighbours" in n for n in res.notes), res.notes
        assert res.anchors.sum() >= 1 and res.region.any()
        assert res.map.shape == (full.n_verts,)


# ----------------------------------------------------------------------------- hard input still works


def _noisy_sphere(seed=0, s=2) -> Mesh:
    m = icosphere(s)
    rng = np.random.default_rng(seed)
    return m.with_vertices(m.vertices * (1 + 0.1 * rng.random((m.n_verts, 1))))


def test_several_components(tmp_path):
    a, b = icosphere(2), icosphere(1)
    m = merge(a, b.with_vertices(b.vertices + [5.0, 0, 0]))
    p = tmp_path / "two.ply"
    write_mesh(p, m)
    with pytest.warns(MeshWarning, match="2 connected components"):
        m2 = read_mesh(p)
    ops = compute_operators(m2, k=6)
    assert np.all(np.isfinite(ops.evecs))
    assert np.abs(ops.evals[:2]).max() < 1e-8 and ops.evals[2] > 1e-3   # one zero eigenvalue per component


def test_non_manifold_edge(tmp_path):
    g = grid(8)
    # a flap: a third triangle on an interior edge
    E, counts = edge_counts(g.faces)
    e = E[np.flatnonzero(counts == 2)[len(E) // 3]]
    v = np.vstack([g.vertices, [[g.vertices[e].mean(0)[0], g.vertices[e].mean(0)[1], 0.5]]])
    f = np.vstack([g.faces, [[e[0], e[1], len(v) - 1]]])
    p = tmp_path / "nm.obj"
    p.write_bytes(obj_text(v, f))
    with pytest.warns(MeshWarning, match="non-manifold"):
        m = read_mesh(p)
    assert len(non_manifold_edges(m.faces)) == 1
    for kind in ("cotan", "robust"):
        ops = compute_operators(m, k=8, laplacian_kind=kind)
        assert np.all(np.isfinite(ops.evals)) and ops.evals[0] > -1e-8


def test_boundaries_and_holes(tmp_path):
    g = grid(12)
    c = g.vertices[g.faces].mean(1)
    keep = np.linalg.norm(c[:, :2] - c[:, :2].mean(0), axis=1) > 0.2  # punch a hole
    p = tmp_path / "holey.off"
    p.write_bytes(off_text(g.vertices, g.faces[keep]))
    m = read_mesh(p)
    assert n_boundary_loops(m) == 2
    for boundary in ("neumann", "dirichlet"):
        ops = compute_operators(m, k=8, boundary=boundary)
        assert np.all(np.isfinite(ops.evecs))


def test_unreferenced_and_duplicate_vertices(tmp_path):
    m = icosphere(1)
    # an unreferenced vertex first, and a duplicate (same position) of vertex 0 used by one face
    v = np.vstack([[[9.0, 9, 9]], m.vertices, m.vertices[:1]])
    f = m.faces + 1
    f[0] = np.where(f[0] == 1, len(v) - 1, f[0])
    p = tmp_path / "dup.ply"
    p.write_bytes(ply_ascii(v, f))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshWarning)
        r = read_mesh(p)
    assert r.n_verts == len(v) - 1 and r.n_original_vertices == len(v)
    assert 0 not in r.vertex_map
    np.testing.assert_allclose(r.vertices, v[r.vertex_map], atol=1e-6)
    ops = compute_operators(r, k=8)
    assert np.all(np.isfinite(ops.evecs))
    assert r.to_original(np.ones(r.n_verts), fill=0)[0] == 0


def test_scale_and_rigid_pose_invariance():
    """After normalize_area, eigenvalues and WKS do not see scale, rotation or translation."""
    from partialmatch.descriptors import wks

    m = _noisy_sphere(seed=3)
    moved = m.with_vertices(37.0 * m.vertices @ random_rotation(5).T + [3.0, -2.0, 100.0])
    a, _ = normalize_area(m)
    b, _ = normalize_area(moved)
    oa, ob = compute_operators(a, k=20), compute_operators(b, k=20)
    np.testing.assert_allclose(oa.evals, ob.evals, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(wks(oa.evals, oa.evecs, n_descr=16), wks(ob.evals, ob.evecs, n_descr=16),
                               rtol=1e-5, atol=1e-7)


def test_very_different_resolutions():
    """A coarse part on a fine full shape (and the reverse) matches without error."""
    fine, coarse = icosphere(4), _noisy_sphere(s=2)
    keep = coarse.vertices[:, 2] > -0.2
    from partialmatch.synthetic import submesh

    part = submesh(coarse, keep)
    for full, p in ((fine, part), (coarse, submesh(fine, fine.vertices[:, 2] > 0.0))):
        res = _small_matcher().match(full, p)
        assert res.region.shape == (full.n_verts,) and res.region.any()
        assert res.map.shape == (p.n_verts,) and (res.map >= 0).all()


# ----------------------------------------------------------------------------- nothing lost


def test_failed_writes_leave_old_files(tmp_path, monkeypatch):
    """write_map / write_mesh / cache.save write a temporary file and rename it: a
    failure in the middle leaves the previous file and no temporary behind."""
    import trimesh

    target = tmp_path / "out.map"
    write_map(target, np.arange(4))
    before = target.read_bytes()

    def boom(path, *a, **k):
        Path(path).write_text("half")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savetxt", boom)
    with pytest.raises(OSError):
        write_map(target, np.arange(9))
    assert target.read_bytes() == before
    monkeypatch.undo()

    mesh_path = tmp_path / "m.ply"
    write_mesh(mesh_path, icosphere(1))
    before = mesh_path.read_bytes()
    monkeypatch.setattr(trimesh.Trimesh, "export", lambda self, path, **k: boom(path))
    with pytest.raises(OSError):
        write_mesh(mesh_path, icosphere(2))
    assert mesh_path.read_bytes() == before
    monkeypatch.undo()

    cache = Cache(tmp_path / "c")
    cache.save("k", a=np.arange(3))
    monkeypatch.setattr(np, "savez", lambda fh, **k: (fh.write(b"PK"), boom(tmp_path / "x"))[1])
    with pytest.raises(OSError):
        cache.save("k", a=np.arange(5))
    np.testing.assert_array_equal(cache.load("k")["a"], np.arange(3))
    monkeypatch.undo()
    leftovers = [p.name for p in tmp_path.rglob("*") if p.name.startswith(".") and p.name.endswith(".tmp" + p.suffix)]
    assert leftovers == []


def test_match_out_in_input_folder_keeps_inputs(tmp_path, capsys):
    full, part = tmp_path / "full.off", tmp_path / "part.obj"
    write_mesh(full, icosphere(3))
    m = icosphere(3)
    from partialmatch.synthetic import submesh

    write_mesh(part, submesh(m, m.vertices[:, 0] > -0.3))
    before = {p: p.read_bytes() for p in (full, part)}
    rc = main(["match", str(full), str(part), "--features", "wks", "--out", str(tmp_path), "--json"])
    assert rc == 0, capsys.readouterr().err
    out = json.loads(capsys.readouterr().out)
    assert {Path(v).name for v in out["files"].values()} >= {"region.txt", "map.map", "full_region.ply"}
    assert {p: p.read_bytes() for p in (full, part)} == before
    assert len((tmp_path / "region.txt").read_text().split()) == m.n_verts


def test_match_field_and_zoomout_options(tmp_path, capsys):
    """`--field rff` and `--zoomout` run end to end; ZoomOut's image only adds anchors."""
    from partialmatch.synthetic import submesh

    full, part = tmp_path / "full.off", tmp_path / "part.off"
    m = icosphere(3)
    write_mesh(full, m)
    write_mesh(part, submesh(m, m.vertices[:, 0] > -0.3))
    runs = {}
    for extra in ((), ("--zoomout",), ("--field", "rff")):
        rc = main(["match", str(full), str(part), "--features", "wks", "--json", *extra])
        assert rc == 0, capsys.readouterr().err
        runs[extra] = json.loads(capsys.readouterr().out)
    assert runs[("--zoomout",)]["anchors"] >= runs[()]["anchors"]
    assert 0 < runs[("--field", "rff")]["region_vertices"] <= m.n_verts


def test_match_several_parts_one_line_and_one_folder_each(tmp_path, capsys):
    """``match FULL PART PART``: each part matched as on its own, its files in a folder of
    its name, a JSON line each; parts of one name and --p2p with several are refused
    before anything is matched."""
    from partialmatch.synthetic import submesh

    m = icosphere(3)
    full, a, b = tmp_path / "full.off", tmp_path / "a.off", tmp_path / "b.ply"
    write_mesh(full, m)
    write_mesh(a, submesh(m, m.vertices[:, 0] > -0.3))
    write_mesh(b, submesh(m, m.vertices[:, 2] > 0.1))
    out = tmp_path / "out"
    assert main(["match", str(full), str(a), str(b), "--features", "wks", "--out", str(out), "--json"]) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [Path(x["part"]).name for x in lines] == ["a.off", "b.ply"]
    for x, name in zip(lines, ("a", "b")):
        assert Path(x["files"]["region"]).parent == out / name
        assert main(["match", str(full), x["part"], "--features", "wks", "--json"]) == 0
        alone = json.loads(capsys.readouterr().out)
        assert alone["region_vertices"] == x["region_vertices"] and alone["anchors"] == x["anchors"]
    assert main(["match", str(full), str(a), str(b), "--features", "wks"]) == 0
    text = capsys.readouterr().out
    assert "[1/2]" in text and "[2/2]" in text and text.count("region:") == 2
    twin = tmp_path / "sub" / "a.ply"
    twin.parent.mkdir()
    write_mesh(twin, submesh(m, m.vertices[:, 1] > 0.0))
    _assert_one_line_error(main(["match", str(full), str(a), str(twin), "--features", "wks", "--out", str(out)]),
                           capsys.readouterr().err, "named a:")
    _assert_one_line_error(main(["match", str(a), str(b), str(full), "--p2p", "--features", "wks"]),
                           capsys.readouterr().err, "--p2p")


def test_match_refuses_to_overwrite_an_input(tmp_path, capsys):
    full = tmp_path / "full_region.ply"  # the name of one of match's outputs
    write_mesh(full, icosphere(2))
    before = full.read_bytes()
    rc = main(["match", str(full), str(full), "--features", "wks", "--out", str(tmp_path)])
    _assert_one_line_error(rc, capsys.readouterr().err, full)
    assert full.read_bytes() == before


def _cache_worker(root: str, rounds: int) -> None:
    import os

    os.environ["OMP_NUM_THREADS"] = "1"
    from partialmatch.cache import Cache
    from partialmatch.geometry import get_operators
    from partialmatch.synthetic import icosphere

    cache = Cache(root)
    for r in range(rounds):
        for s, k in ((2, 12), (3, 16)):
            key = cache.key("operators", "1", np.zeros(1), round=r)  # also hammer a shared raw key
            cache.save(key, a=np.full(1000, r))
            got = cache.load(key)
            assert got is None or got["a"].shape == (1000,)
            get_operators(icosphere(s), k=k, cache=cache)


def test_two_processes_share_a_cache(tmp_path):
    root = tmp_path / "shared-cache"
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_cache_worker, args=(str(root), 3)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
    assert [p.exitcode for p in procs] == [0, 0]
    entries = sorted(root.glob("*.npz"))
    assert len(entries) == 2 + 3 and not list(root.glob(".*.tmp*"))
    cache = Cache(root)
    assert all(cache.load(p.stem) is not None for p in entries)
    for s, k in ((2, 12), (3, 16)):
        fresh = compute_operators(icosphere(s), k=k)
        cached = get_operators(icosphere(s), k=k, cache=cache)
        np.testing.assert_allclose(cached.evals, fresh.evals, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(np.abs(cached.evecs.T @ (fresh.mass[:, None] * fresh.evecs)).max(0), 1, atol=1e-6)


def test_corrupted_cache_entry_is_recomputed(tmp_path):
    cache = Cache(tmp_path / "c")
    m = icosphere(2)
    ops = get_operators(m, k=10, cache=cache)
    (entry,) = list(cache.root.glob("*.npz"))
    for garbage in (entry.read_bytes()[:100], b"\0" * 64, b""):
        entry.write_bytes(garbage)
        again = get_operators(m, k=10, cache=cache)
        np.testing.assert_allclose(again.evals, ops.evals)
        assert cache.load(entry.stem) is not None  # rewritten, valid


def test_bench_resumes_and_skips_finished_pairs(tmp_path, monkeypatch):
    """run_benchmark on the synthetic set with the training-free method only: a
    second run with limit=2 reuses the first pair's row and computes only the second;
    a line cut by an interruption is ignored."""
    import partialmatch.bench as bench
    import partialmatch.datasets.synthetic as syn
    from partialmatch.anchors import AnchorConfig
    from partialmatch.fields import FieldConfig

    real_make = syn.make_pair
    monkeypatch.setattr(syn, "make_pair", lambda pose, cut: real_make(pose, cut, subdivisions=3))
    computed = []
    real_run = bench.run_pair

    def spy(pair, matchers, config):
        computed.append(pair.name)
        return real_run(pair, matchers, config)

    monkeypatch.setattr(bench, "run_pair", spy)
    cfg = bench.BenchConfig(methods=("wks+lbo",), anchors=AnchorConfig(), field=FieldConfig(steps=20, batch=None))
    out = tmp_path / "bench.json"
    r1 = bench.run_benchmark("synthetic", limit=1, config=cfg, json_out=out, progress=False, log=lambda s: None)
    assert len(computed) == 1 and r1["n_pairs"] == 1
    partial = Path(str(out) + ".partial.jsonl")
    with open(partial, "a") as fh:
        fh.write('{"name": "articulated_pose1_cut1", "meth')  # an interrupted write
    r2 = bench.run_benchmark("synthetic", limit=2, config=cfg, json_out=out, progress=False, log=lambda s: None)
    assert computed == [r1["pairs"][0]["name"], "articulated_pose1_cut1"]
    assert r2["n_pairs"] == 2 and r2["pairs"][0] == r1["pairs"][0]
    written = json.loads(out.read_text())
    assert written["n_pairs"] == 2
    assert written["settings"]["config"]["region_scale"] == list(bench.DEFAULT_REGION_SCALE)   # what ran, recorded
    assert 0 <= r2["iou"] <= 1
    # other settings: the rows of the earlier runs are not reused
    logged = []
    other = bench.BenchConfig(methods=("wks+lbo",), anchors=AnchorConfig(), field=FieldConfig(steps=10, batch=None))
    bench.run_benchmark("synthetic", limit=2, config=other, json_out=out, progress=False, log=logged.append)
    assert computed[2:] == [r1["pairs"][0]["name"], "articulated_pose1_cut1"]
    assert any("2 rows of other settings ignored" in line for line in logged)
    # the device is not a setting that changes the rows
    same = bench.BenchConfig(methods=("wks+lbo",), anchors=AnchorConfig(), field=FieldConfig(steps=10, batch=None),
                             device="cpu")
    bench.run_benchmark("synthetic", limit=2, config=same, json_out=out, progress=False, log=lambda s: None)
    assert len(computed) == 4


def test_resume_rows_by_another_key_and_only_of_the_same_settings(tmp_path):
    """The resume file of a benchmark whose rows are (pair, variant): ``finished_rows``
    keys them as asked, drops a line cut by an interruption and the rows of other
    settings, and ``append_row`` starts a fresh line after the cut one."""
    from partialmatch.bench import append_row, finished_rows

    out = tmp_path / "t.json"
    path, done = finished_rows(out, True, log=lambda s: None, settings={"seed": 0})
    assert done == {}
    append_row(path, {"name": "a", "variant": "stored", "iou": 0.5}, {"seed": 0})
    append_row(path, {"name": "a", "variant": "rotated", "iou": 0.25}, {"seed": 1})
    with open(path, "a") as fh:
        fh.write('{"name": "b", "vari')                                     # cut by an interruption
    append_row(path, {"name": "a", "variant": "rotated", "iou": 0.75}, {"seed": 0})
    key = lambda r: (r["name"], r["variant"])                               # noqa: E731
    _, done = finished_rows(out, True, log=lambda s: None, settings={"seed": 0}, key=key)
    assert done == {("a", "stored"): {"name": "a", "variant": "stored", "iou": 0.5},
                    ("a", "rotated"): {"name": "a", "variant": "rotated", "iou": 0.75}}


def test_bench_resume_ignores_rows_of_other_weights(tmp_path, monkeypatch):
    """A checkpoint file replaced between two runs (same name, same settings, other
    weights, as when shipped models are retrained) makes its finished rows stale."""
    import shutil

    import partialmatch.bench as bench
    import partialmatch.datasets.synthetic as syn
    from partialmatch.training import checkpoint_path, load_checkpoint, save_checkpoint

    real_make = syn.make_pair
    monkeypatch.setattr(syn, "make_pair", lambda pose, cut: real_make(pose, cut, subdivisions=3))
    ckpt = tmp_path / "model.pt"
    shutil.copy(checkpoint_path("synthetic"), ckpt)
    cfg = bench.BenchConfig(methods=("anchors",), geodesic_samples=0)
    out = tmp_path / "bench.json"
    kw = dict(checkpoint=str(ckpt), limit=1, config=cfg, json_out=out, progress=False)
    r1 = bench.run_benchmark("synthetic", log=lambda s: None, **kw)
    assert r1["pairs"][0]["weights"] == bench.weights_id(str(ckpt))
    logged = []
    bench.run_benchmark("synthetic", log=logged.append, **kw)
    assert any("resuming: 1 pairs already done" in line for line in logged)
    state = load_checkpoint(ckpt)
    state["state_dict"] = {k: v + 0.01 if v.is_floating_point() else v for k, v in state["state_dict"].items()}
    save_checkpoint(ckpt, state)
    logged.clear()
    r3 = bench.run_benchmark("synthetic", log=logged.append, **kw)
    assert any("1 rows of other weights ignored" in line for line in logged)
    assert r3["pairs"][0]["weights"] == bench.weights_id(str(ckpt)) != r1["pairs"][0]["weights"]


def test_drop_stale_keeps_only_rows_of_the_current_weights(tmp_path):
    """The resume check that bench, bench cp2p and the discretisation script share: a row
    stays only if it records the hash of the checkpoint that would score it now; a row
    without a record goes, a row with no network to check stays; a missing file is the
    project's error."""
    from partialmatch.bench import drop_stale, weights_id

    a, b = tmp_path / "a.pt", tmp_path / "b.pt"
    a.write_bytes(b"one")
    b.write_bytes(b"two")
    done = {"p1": {"weights": weights_id(str(a))}, "p2": {"weights": weights_id(str(a))}, "p3": {}, "p4": {}}
    which = {"p1": str(a), "p2": str(b), "p3": str(a), "p4": None}
    logged = []
    drop_stale(done, which.get, tmp_path / "x.partial.jsonl", logged.append)
    assert sorted(done) == ["p1", "p4"] and "2 rows of other weights ignored" in logged[0]
    assert weights_id(f"{a},{b}") == f"{weights_id(str(a))},{weights_id(str(b))}"
    with pytest.raises(CheckpointError, match="not found"):
        weights_id(str(tmp_path / "gone.pt"))


def test_outputs_get_the_usual_file_mode(tmp_path):
    """Atomic writes go through mkstemp (mode 0600); the result must have the mode a
    plain open() gives (0666 & ~umask), so shared outputs and caches stay readable."""
    import os

    mask = os.umask(0)
    os.umask(mask)
    for p in (write_map(tmp_path / "a.map", np.arange(3)), write_mesh(tmp_path / "m.off", icosphere(0)),
              Cache(tmp_path / "c").save("k", a=np.arange(2))):
        assert (p.stat().st_mode & 0o777) == 0o666 & ~mask


def test_odd_file_names(tmp_path, capsys):
    folder = tmp_path / "a folder with spaces" / "ünï"
    folder.mkdir(parents=True)
    p = folder / "mesh name.obj"
    write_mesh(p, icosphere(1))
    assert read_mesh(p).n_verts == 42
    assert main(["info", str(p), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["vertices"] == 42
    bad = folder / "bad ü.off"
    bad.write_text("OFF\n3 1 0\n0 0 0\n")
    _assert_one_line_error(main(["info", str(bad)]), capsys.readouterr().err, bad)


def test_cli_match_rejects_triangle_soup(tmp_path, capsys):
    """More components than eigenpairs leaves no spectrum for the features: a MeshError
    naming the file, not a numpy/ValueError traceback."""
    rng = np.random.default_rng(0)
    soup = tmp_path / "soup.ply"
    write_mesh(soup, Mesh(rng.standard_normal((450, 3)), np.arange(450).reshape(-1, 3)))
    full = tmp_path / "full.off"
    write_mesh(full, icosphere(3))
    for extra in ([], ["--p2p"]):
        line = _assert_one_line_error(main(["match", str(full), str(soup), "--features", "wks", *extra]),
                                      capsys.readouterr().err, soup)
        assert "150 connected components" in line


def _assert_loader_and_bench_refuse(dataset: str, data_dir: Path, bad: Path, capsys) -> str:
    """Loading ``dataset`` from ``data_dir`` raises a CorrespondenceError about rows that
    names the ``bad`` file, and `partialmatch bench` exits 2 with one line naming it.
    Returns the loader's message."""
    from partialmatch.datasets import load_pairs

    with pytest.raises(CorrespondenceError, match="rows") as ei:
        list(load_pairs(dataset, data_dir))
    assert str(bad) in str(ei.value)
    rc = main(["bench", dataset, "--data-dir", str(data_dir), "--methods", "wks+lbo", "--quiet"])
    _assert_one_line_error(rc, capsys.readouterr().err, bad)
    return str(ei.value)


def test_dataset_with_wrong_length_ground_truth(tmp_path, capsys):
    """A SHREC'16-layout folder whose .baryc_gt has one row too few: CorrespondenceError
    naming the file, from the loader and from `partialmatch bench` (exit 2)."""
    root = tmp_path / "shrec16"
    (root / "null").mkdir(parents=True)
    (root / "cuts").mkdir()
    full = icosphere(2)
    write_mesh(root / "null" / "cat.off", full)
    write_mesh(root / "cuts" / "cuts_cat_shape_1.off", full)
    gt = root / "cuts" / "cuts_cat_shape_1.baryc_gt"
    gt.write_text("".join(f"{i + 1} 1 0 0\n" for i in range(full.n_verts - 1)))
    message = _assert_loader_and_bench_refuse("shrec16-cuts", tmp_path, gt, capsys)
    assert "\n" not in message


def _tiny_train(out: Path, max_epochs: int, resume: bool = False) -> dict:
    from partialmatch.layers import DiffusionNetConfig
    from partialmatch.training import TrainConfig, train

    return train(dataset="synthetic", fold="all", seed=3, out=out, max_epochs=max_epochs, resume=resume,
                 limit_shapes=2, net_cfg=DiffusionNetConfig(width=8, n_blocks=1, out_channels=8, k_eig=16),
                 train_cfg=TrainConfig(full_verts=400), progress=False)


@pytest.fixture
def _restore_denormals():
    """`train` calls torch.set_flush_denormal(True), process-wide; undo it so later
    tests (hypothesis refuses to run in flush-to-zero mode) see the normal FPU state."""
    import torch

    yield
    torch.set_flush_denormal(False)


def test_train_init_starts_from_the_given_weights(tmp_path, _restore_denormals):
    """``init`` (fine-tuning) takes the checkpoint's network configuration and weights,
    and records where it started."""
    import torch

    from partialmatch.layers import DiffusionNetConfig
    from partialmatch.training import TrainConfig, load_checkpoint, train

    base = _tiny_train(tmp_path / "base.pt", 1)
    tuned = train(dataset="synthetic", fold="all", seed=4, out=tmp_path / "tuned.pt", max_epochs=1, limit_shapes=2,
                  net_cfg=DiffusionNetConfig(width=32), train_cfg=TrainConfig(full_verts=400, lr=1e-12),
                  progress=False, init=tmp_path / "base.pt")
    assert tuned["net_config"] == base["net_config"] and tuned["init"] == str(tmp_path / "base.pt")
    for k, v in load_checkpoint(tmp_path / "base.pt")["state_dict"].items():   # lr 1e-12: barely moved
        torch.testing.assert_close(tuned["state_dict"][k], v, atol=1e-6, rtol=0)


def test_interrupted_train_resumes(tmp_path, monkeypatch, _restore_denormals):
    """`train` killed in the middle of an epoch (KeyboardInterrupt in a loss call) and in
    the middle of writing its checkpoint keeps the last complete checkpoint; resuming
    from it gives the same weights as a run that was never interrupted."""
    import torch

    import partialmatch.datasets.synthetic as syn
    import partialmatch.training as training

    real_make = syn.make_pair
    monkeypatch.setattr(syn, "make_pair", lambda pose, cut: real_make(pose, cut, subdivisions=3))
    a, b = tmp_path / "a.pt", tmp_path / "b.pt"
    _tiny_train(a, 1)
    after_one = a.read_bytes()

    real_loss, calls = training.pair_loss, []

    def interrupted_loss(*args, **kw):
        calls.append(1)
        if len(calls) == 2:  # the second pair of epoch 2
            raise KeyboardInterrupt
        return real_loss(*args, **kw)

    monkeypatch.setattr(training, "pair_loss", interrupted_loss)
    with pytest.raises(KeyboardInterrupt):
        _tiny_train(a, 3, resume=True)
    assert a.read_bytes() == after_one  # epoch 1's checkpoint, untouched
    monkeypatch.setattr(training, "pair_loss", real_loss)

    real_save = torch.save

    def killed_while_saving(obj, f, *args, **kw):
        Path(f).write_bytes(b"PK\x03\x04 half a checkpoint")
        raise KeyboardInterrupt

    monkeypatch.setattr(torch, "save", killed_while_saving)
    with pytest.raises(KeyboardInterrupt):
        _tiny_train(a, 2, resume=True)
    assert a.read_bytes() == after_one  # a half-written checkpoint never replaces the last one
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".") and ".tmp" in p.name]
    monkeypatch.setattr(torch, "save", real_save)

    resumed = _tiny_train(a, 2, resume=True)
    fresh = _tiny_train(b, 2)
    assert resumed["epoch"] == fresh["epoch"] == 2
    assert [r["epoch"] for r in resumed["losses"]] == [1, 2]
    for key in fresh["state_dict"]:
        torch.testing.assert_close(resumed["state_dict"][key], fresh["state_dict"][key])


def test_interrupted_bench_resumes(tmp_path, monkeypatch):
    """`run_benchmark` interrupted (KeyboardInterrupt) during its third pair keeps the two
    finished pairs in ``<json>.partial.jsonl``; the rerun computes only the rest and
    its result equals an uninterrupted run's."""
    import partialmatch.bench as bench
    import partialmatch.datasets.synthetic as syn
    from partialmatch.fields import FieldConfig

    real_make = syn.make_pair
    monkeypatch.setattr(syn, "make_pair", lambda pose, cut: real_make(pose, cut, subdivisions=3))
    real_run, computed = bench.run_pair, []

    def spy(pair, matchers, config):
        computed.append(pair.name)
        if len(computed) == 3 and interrupt:
            raise KeyboardInterrupt
        return real_run(pair, matchers, config)

    monkeypatch.setattr(bench, "run_pair", spy)
    cfg = bench.BenchConfig(methods=("wks+lbo",), field=FieldConfig(steps=20, batch=None), geodesic_samples=0)
    out = tmp_path / "bench.json"
    quiet = dict(config=cfg, progress=False, log=lambda s: None)
    interrupt = True
    with pytest.raises(KeyboardInterrupt):
        bench.run_benchmark("synthetic", limit=4, json_out=out, **quiet)
    assert not out.exists()
    done = [json.loads(line)["name"] for line in Path(str(out) + ".partial.jsonl").read_text().splitlines()]
    assert done == computed[:2]
    interrupt, computed[:] = False, []
    resumed = bench.run_benchmark("synthetic", limit=4, json_out=out, **quiet)
    names = [r["name"] for r in resumed["pairs"]]
    assert names[:2] == done and computed == names[2:] and len(names) == 4
    computed[:] = []
    fresh = bench.run_benchmark("synthetic", limit=4, json_out=tmp_path / "fresh.json", **quiet)
    assert len(computed) == 4
    assert [r["methods"]["wks+lbo"]["iou"] for r in resumed["pairs"]] == \
        pytest.approx([r["methods"]["wks+lbo"]["iou"] for r in fresh["pairs"]])


def test_baryc_gt_problems(tmp_path):
    """read_baryc_gt: wrong row count, triangle index out of range, non-numeric, NaN,
    wrong column count -- each a one-line CorrespondenceError naming the file."""
    from partialmatch.correspondence import read_baryc_gt

    full = icosphere(1)
    p = tmp_path / "part.baryc_gt"
    good = "".join(f"{i + 1} 0.2 0.3 0.5\n" for i in range(6))
    p.write_text(good)
    assert len(read_baryc_gt(p, full, n_part=6)) == 6
    cases = [(good, dict(n_part=7), r"6 rows but the partial shape has 7"),
             (good + f"{full.n_faces + 1} 1 0 0\n", {}, r"triangle index \d+ on line 7 out of range"),
             ("0 1 0 0\n", {}, r"out of range"),
             (good + "3 a 0 0\n", {}, r"non-numeric"),
             (good + "3 nan 0 0\n", {}, r"NaN or infinite"),
             ("3 0.5 0.5\n", {}, r"columns"),
             ("", {}, r"empty")]
    for text, kw, pattern in cases:
        p.write_text(text)
        with pytest.raises(CorrespondenceError, match=pattern) as ei:
            read_baryc_gt(p, full, **kw)
        assert str(p) in str(ei.value) and "\n" not in str(ei.value)


def test_pfarm_map_with_wrong_length(tmp_path, capsys):
    """A PFARM-layout folder whose .map has a row too many: CorrespondenceError from the
    loader, exit 2 and one line from `partialmatch bench pfarm`."""
    root = tmp_path / "pfarm"
    (root / "shapes").mkdir(parents=True)
    (root / "maps").mkdir()
    full = icosphere(2)
    write_mesh(root / "shapes" / "base.off", full)
    write_mesh(root / "shapes" / "cut-1.off", full)
    m = root / "maps" / "cut-1_base.map"
    m.write_text("".join(f"{i}\n" for i in range(full.n_verts + 1)))
    _assert_loader_and_bench_refuse("pfarm", tmp_path, m, capsys)


def test_corrupt_checkpoint_subprocess(tmp_path):
    """The real process with a corrupt checkpoint: exit 2, one stderr line naming it, no traceback."""
    mesh = tmp_path / "full.off"
    write_mesh(mesh, icosphere(2))
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x80\x02corrupt" * 50)
    r = subprocess.run([sys.executable, "-m", "partialmatch", "match", str(mesh), str(mesh), "--checkpoint", str(bad)],
                       capture_output=True, text=True, timeout=120)
    line = _assert_one_line_error(r.returncode, r.stderr, bad)
    assert "checkpoint" in line


def test_repaired_faces_are_reported_by_info(tmp_path, capsys):
    """Faces with a repeated vertex are removed, not an error: `info` exits 0 and lists the repair."""
    p = tmp_path / "rep.off"
    p.write_bytes(off_text(TET_V, np.vstack([TET_F, [[0, 1, 1]], [[2, 2, 2]]])))
    assert main(["info", str(p), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["faces"] == 4 and any("2 faces with a repeated vertex" in s for s in info["problems"])


def test_binary_ply_face_lists(tmp_path, capsys):
    """Binary PLY face lists: a corrupted list length and faces of mixed sizes (which
    trimesh cannot read in binary) each give a one-line MeshError saying so; a file of
    quads reads."""
    m = icosphere(1)
    data = ply_binary(m.vertices, m.faces)
    faces_at = len(data) - 13 * m.n_faces
    cases = []
    for value, pattern in ((200, r"corrupt face lists from face 7"), (1, r"face 7 has 1 vertices")):
        bad = bytearray(data)
        bad[faces_at + 13 * 7] = value
        cases.append((bytes(bad), pattern))
    quad = bytes([4]) + np.array([*m.faces[0], m.faces[1][2]], "<i4").tobytes()
    cases.append((data[:faces_at] + quad + data[faces_at + 13:], r"different sizes .* convert it"))
    for i, (blob, pattern) in enumerate(cases):
        p = tmp_path / f"case{i}.ply"
        p.write_bytes(blob)
        with pytest.raises(MeshError, match=pattern):
            read_mesh(p)
        _assert_one_line_error(main(["info", str(p)]), capsys.readouterr().err, p)
    head = data[:faces_at].decode("latin-1").replace(f"element face {m.n_faces}", "element face 1").encode("latin-1")
    p = tmp_path / "quad.ply"
    p.write_bytes(head + bytes([4]) + np.array([0, 1, 2, 3], "<i4").tobytes())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshWarning)
        assert read_mesh(p).n_faces == 2


def test_discretisation_variants_and_their_ground_truth():
    """benchmarks/discretisation.py: every variant of a cap of a sphere keeps the
    cap's surface (one boundary loop, one component, area within 2%), has about the
    vertex count asked for, and its transferred ground truth puts each vertex where
    it is on the full shape (the cap's vertices ARE full-shape vertices here)."""
    from partialmatch.mesh import total_area, vertex_components
    from partialmatch.synthetic import submesh

    disc = load_benchmark("discretisation")
    full = icosphere(4)
    cap = submesh(full, full.vertices[:, 2] > 0.2, name="cap")
    corr = Correspondence.from_vertex_indices(cap.vertex_map, full.n_verts)
    cap = Mesh(cap.vertices, cap.faces, "cap")
    want = {"original": 1.0, "decimate_0.25": 0.25, "decimate_0.5": 0.5, "subdivide": 3.9, "remesh": 1.0}
    for variant, ratio in want.items():
        m = disc.make_variant(cap, variant)
        assert m.n_verts / cap.n_verts == pytest.approx(ratio, rel=0.05), variant
        assert n_boundary_loops(m) == 1 and vertex_components(m)[0] == 1 and not len(non_manifold_edges(m.faces))
        assert total_area(m) == pytest.approx(total_area(cap), rel=0.02), variant
        c, max_dist = disc.transfer_correspondence(cap, corr, m, full)
        assert c.matched.all() and len(c) == m.n_verts
        err = np.linalg.norm(c.points(full.vertices) - m.vertices, axis=1).max()
        assert err <= max_dist + 1e-9 and max_dist < 0.02, (variant, err, max_dist)
    assert disc.edge_cv(disc.make_variant(cap, "remesh")) < 0.35


def test_run_script_turns_project_errors_into_exit_2(capsys):
    from partialmatch.errors import MeshError, run_script

    def bad():
        raise MeshError("truncated", "x.off")

    with pytest.raises(SystemExit) as e:
        run_script(bad)
    assert e.value.code == 2 and capsys.readouterr().err.strip() == "error: x.off: truncated"
    with pytest.raises(SystemExit) as e:
        run_script(lambda: 0)
    assert e.value.code == 0


def test_bench_means_count_the_warned_matches_and_the_table_shows_them():
    """A method whose rows carry ``mutual_fraction`` gets ``warned``, the matches under
    ``LOW_MUTUAL_FRACTION``; rows without it (partial-to-partial) get none."""
    from partialmatch.bench import format_table, method_means
    from partialmatch.matching import LOW_MUTUAL_FRACTION

    low, high = LOW_MUTUAL_FRACTION / 2, LOW_MUTUAL_FRACTION * 2
    row = lambda f: {"methods": {"lbo": {"precision": 1.0, "recall": 1.0, "iou": 1.0, "seconds": 1.0,
                                         "mutual_fraction": f}}}
    means = method_means([row(low), row(high), row(low)], "lbo")
    assert means["warned"] == 2
    table = format_table({"dataset": "d", "n_pairs": 3, "methods": {"lbo": means}}).splitlines()
    assert table[1].split()[-1] == "warned" and table[2].split()[-1] == "2"
    assert "warned" not in method_means([row(None)], "lbo")
