"""Reading and writing meshes (``.off``, ``.ply``, ``.obj``) and small result files.

Parsing is trimesh's; this module adds the checks (every failure is a
:class:`~partialmatch.errors.MeshError` naming the file and the problem), the
cleaning of :func:`partialmatch.mesh.clean`, and atomic writes.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np

from partialmatch.errors import MeshError
from partialmatch.mesh import Mesh, clean

MESH_SUFFIXES = (".off", ".ply", ".obj")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    A reader never sees a half-written file, and a failure leaves ``path`` as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _check_off_header(path: Path) -> None:
    """Check an OFF file line by line: header counts against the body, numeric
    tokens, face indices in range. (trimesh parses, but some of these it lets
    through or reports as a numpy error.)"""
    with open(path, "rb") as fh:
        data = fh.read()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise MeshError("OFF file is not text (binary OFF is not supported)", path) from None
    lines = [t for t in (ln.split("#", 1)[0].split() for ln in text.splitlines()) if t]
    if not lines:
        raise MeshError("empty file", path)
    head = lines[0]
    if not head[0].upper().endswith("OFF"):
        raise MeshError(f"not an OFF file (header {head[0][:20]!r})", path)
    counts, body = (head[1:], lines[1:]) if len(head) > 1 else ((lines[1] if len(lines) > 1 else []), lines[2:])
    if len(counts) < 2:
        raise MeshError("truncated OFF header: expected vertex and face counts", path)
    try:
        nv, nf = int(counts[0]), int(counts[1])
    except ValueError:
        raise MeshError(f"OFF header counts are not integers: {' '.join(counts)[:40]!r}", path) from None
    if nv <= 0:
        raise MeshError(f"OFF header has {nv} vertices", path)
    if nf < 0:
        raise MeshError(f"OFF header has {nf} faces", path)
    if len(body) < nv + nf:
        have_v = min(len(body), nv)
        if have_v < nv:
            raise MeshError(f"truncated: header says {nv} vertices but the file holds {have_v}", path)
        raise MeshError(f"truncated: header says {nf} faces but the file holds {len(body) - nv}", path)
    for i, row in enumerate(body[:nv]):
        if len(row) < 3:
            raise MeshError(f"vertex {i} has {len(row)} coordinates, expected 3", path)
        for t in row[:3]:
            if not _is_float(t):
                raise MeshError(f"non-numeric coordinate {t[:20]!r} at vertex {i}", path)
    for f, row in enumerate(body[nv:nv + nf]):
        if not _is_int(row[0]):
            raise MeshError(f"non-integer face size {row[0][:20]!r} in face {f}", path)
        k = int(row[0])
        if k < 3 or len(row) < 1 + k:
            raise MeshError(f"face {f} is truncated or has {k} vertices", path)
        idx = row[1:1 + k]
        if not all(_is_int(t) for t in idx):
            raise MeshError(f"non-integer vertex index in face {f}", path)
        ints = [int(t) for t in idx]
        if min(ints) < 0:
            raise MeshError(f"negative vertex index {min(ints)} in face {f}", path)
        if max(ints) >= nv:
            raise MeshError(f"face {f} has vertex index {max(ints)} out of range for {nv} vertices", path)
    if len(body) > nv + nf and all(_is_float(t) for t in body[nv + nf]):
        raise MeshError(f"header counts ({nv} vertices, {nf} faces) disagree with the body: {len(body) - nv - nf} extra lines", path)


def _is_float(t: str) -> bool:
    try:
        float(t)
        return True
    except ValueError:
        return False


def _is_int(t: str) -> bool:
    try:
        int(t)
        return True
    except ValueError:
        return False


def read_arrays(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Raw ``(vertices (n, 3) float64, faces (m, 3) int64)`` of a mesh file, unvalidated
    beyond parsing. Polygons are fan-triangulated by trimesh."""
    path = Path(path)
    if not path.exists():
        raise MeshError("no such file", path)
    if path.is_dir():
        raise MeshError("is a folder, not a mesh file", path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise MeshError(f"unsupported mesh format {suffix!r} (use one of {', '.join(MESH_SUFFIXES)})", path)
    if path.stat().st_size == 0:
        raise MeshError("empty file", path)
    if suffix == ".off":
        _check_off_header(path)
    import trimesh

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = trimesh.load(str(path), process=False, force="mesh", skip_materials=True)
    except MeshError:
        raise
    except Exception as exc:  # trimesh raises many types; all mean "cannot parse"
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise MeshError(f"cannot parse {suffix[1:].upper()} file: {msg[:200]}", path) from None
    vertices = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64)
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))))
    if faces.size == 0:
        faces = np.zeros((0, 3), dtype=np.int64)
    return vertices, faces.astype(np.int64, copy=False)


def read_mesh(path: str | os.PathLike, warn: bool = True) -> Mesh:
    """Read, validate and clean a triangle mesh.

    Degenerate/duplicate faces and unreferenced vertices are removed (see
    :func:`partialmatch.mesh.clean`); ``Mesh.vertex_map`` keeps the original indices.

    Raises:
        MeshError: the file is missing, empty, truncated, unparsable, has NaN/inf
            coordinates or out-of-range face indices.
    """
    path = Path(path)
    vertices, faces = read_arrays(path)
    return clean(vertices, faces, name=path.stem, path=str(path), warn=warn)


def write_mesh(path: str | os.PathLike, mesh: Mesh, vertex_colors: np.ndarray | None = None) -> Path:
    """Write ``mesh`` atomically; format by suffix. ``vertex_colors`` ``(n_verts, 3|4)``
    uint8 (PLY and OFF keep them). Returns the path."""
    import trimesh

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise MeshError(f"unsupported mesh format {suffix!r}", path)
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    if vertex_colors is not None:
        tm.visual.vertex_colors = np.asarray(vertex_colors)
    with atomic_path(path) as tmp:
        tm.export(str(tmp), file_type=suffix[1:])
    return path


def write_text_lines(path: str | os.PathLike, values: np.ndarray, fmt: str = "%d") -> Path:
    """Write one value per line, atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        np.savetxt(tmp, np.asarray(values).reshape(-1), fmt=fmt)
    return path


def write_npy(path: str | os.PathLike, array: np.ndarray) -> Path:
    """Save an array as ``.npy``, atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.save(fh, np.asarray(array))
    return path
