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
    mask = os.umask(0)  # mkstemp makes the file 0600; give it the mode a plain open() would
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)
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
        raise MeshError(f"truncated: header says {nv} vertices and {nf} faces ({nv + nf} lines) "
                        f"but the body has {len(body)} lines", path)
    if not _off_body_ok(body, nv, nf):  # the usual case is checked vectorised; otherwise line by line
        try:
            _check_off_rows(body[:nv], body[nv:nv + nf], nv, path)
        except MeshError as exc:
            if len(body) != nv + nf:  # the likelier cause: a wrong count shifted the rows
                raise MeshError(f"header counts ({nv} vertices, {nf} faces) disagree with the body "
                                f"({len(body)} lines): {exc.problem}", path) from None
            raise
    if len(body) > nv + nf and all(_is_float(t) for t in body[nv + nf]):
        raise MeshError(f"header counts ({nv} vertices, {nf} faces) disagree with the body: {len(body) - nv - nf} extra lines", path)


def _check_off_rows(vrows: list[list[str]], frows: list[list[str]], nv: int, path: Path) -> None:
    """Line-by-line check of OFF vertex and face rows, naming the first bad one."""
    for i, row in enumerate(vrows):
        if len(row) < 3:
            raise MeshError(f"vertex {i} has {len(row)} coordinates, expected 3", path)
        for t in row[:3]:
            if not _is_float(t):
                raise MeshError(f"non-numeric coordinate {t[:20]!r} at vertex {i}", path)
    for f, row in enumerate(frows):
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


def _off_body_ok(body: list[list[str]], nv: int, nf: int) -> bool:
    """Vectorised check of the usual OFF body: numeric vertex rows of 3+ values and
    ``3 i j k`` triangle rows with indices in ``[0, nv)``. ``False`` means "not
    sure": the caller then checks line by line to name the problem."""
    vrows, frows = body[:nv], body[nv:nv + nf]
    try:
        if min(map(len, vrows)) < 3:
            return False
        np.array([r[:3] for r in vrows], dtype=np.float64)
        if nf == 0:
            return True
        if set(map(len, frows)) != {4}:
            return False
        f = np.array(frows, dtype=np.int64)
    except (ValueError, OverflowError):
        return False
    return bool((f[:, 0] == 3).all() and f[:, 1:].min() >= 0 and f[:, 1:].max() < nv)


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


_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
              "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}


def _ply_header(data: bytes, path: Path) -> tuple[str, list[tuple[str, int, list[tuple[str, str, str | None]]]], int]:
    """Parse a PLY header: ``(format, [(element, count, [(name, type, list count type)])], body offset)``."""
    if not data.startswith(b"ply"):
        raise MeshError("not a PLY file (first line is not 'ply')", path)
    end = data.find(b"end_header")
    if end < 0:
        raise MeshError("truncated PLY header: no 'end_header' line", path)
    nl = data.find(b"\n", end)
    body_start = nl + 1 if nl >= 0 else len(data)
    try:
        header = data[:end].decode("ascii")
    except UnicodeDecodeError:
        raise MeshError("PLY header is not ASCII text", path) from None
    fmt = None
    elements: list[tuple[str, int, list]] = []
    for line in header.splitlines()[1:]:
        t = line.split()
        if not t or t[0] in ("comment", "obj_info"):
            continue
        if t[0] == "format":
            if len(t) < 2 or t[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise MeshError(f"unknown PLY format line {line.strip()[:40]!r}", path)
            fmt = t[1]
        elif t[0] == "element":
            if len(t) != 3 or not _is_int(t[2]) or int(t[2]) < 0:
                raise MeshError(f"bad PLY element line {line.strip()[:40]!r}", path)
            elements.append((t[1], int(t[2]), []))
        elif t[0] == "property":
            if not elements:
                raise MeshError("PLY property line before any element line", path)
            if len(t) == 5 and t[1] == "list" and t[2] in _PLY_SIZES and t[3] in _PLY_SIZES:
                elements[-1][2].append((t[4], t[3], t[2]))
            elif len(t) == 3 and t[1] in _PLY_SIZES:
                elements[-1][2].append((t[2], t[1], None))
            else:
                raise MeshError(f"bad PLY property line {line.strip()[:40]!r}", path)
        else:
            raise MeshError(f"unknown PLY header line {line.strip()[:40]!r}", path)
    if fmt is None:
        raise MeshError("PLY header has no format line", path)
    return fmt, elements, body_start


def _ply_face_list(props: list) -> int | None:
    """Index of the vertex-index list property of a face element."""
    lists = [i for i, (name, _, ct) in enumerate(props) if ct is not None]
    named = [i for i in lists if props[i][0] in ("vertex_indices", "vertex_index")]
    return (named or lists or [None])[0]


_PLY_DTYPES = {"char": "i1", "uchar": "u1", "int8": "i1", "uint8": "u1", "short": "i2", "ushort": "u2",
               "int16": "i2", "uint16": "u2", "int": "i4", "uint": "u4", "int32": "i4", "uint32": "u4",
               "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def _ply_binary_size(body: bytes, fmt: str, elements: list, path: Path) -> int | None:
    """The exact byte size of a binary PLY body whose only list is the face element's
    vertex-index list; ``None`` for other layouts (not checked). Triangles are checked
    vectorised; from the first face that is not a triangle on, row by row, so that a
    corrupt list length is reported as such. The caller has checked that ``body``
    holds at least the triangle-only size."""
    order = "<" if fmt == "binary_little_endian" else ">"
    offset = 0
    for name, count, props in elements:
        lists = [i for i, (_, _, ct) in enumerate(props) if ct is not None]
        fixed = sum(_PLY_SIZES[typ] for _, typ, ct in props if ct is None)
        if not lists:
            offset += count * fixed
            continue
        if name != "face" or len(lists) != 1 or lists[0] != _ply_face_list(props):
            return None
        i = lists[0]
        _, typ, ct = props[i]
        pre = sum(_PLY_SIZES[t] for _, t, c in props[:i])
        row = fixed + _PLY_SIZES[ct] + 3 * _PLY_SIZES[typ]
        rows = np.frombuffer(body, dtype=np.uint8, count=count * row, offset=offset).reshape(count, row)
        n = rows[:, pre:pre + _PLY_SIZES[ct]].copy().view(order + _PLY_DTYPES[ct]).ravel()
        if (n == 3).all():
            offset += count * row
            continue
        first = int(np.argmax(n != 3))
        if n[first] < 3:
            raise MeshError(f"face {first} has {int(n[first])} vertices", path)
        where = f"from face {first} on (it claims {int(n[first])} vertices)"
        pos, cs, item = offset + first * row, _PLY_SIZES[ct], _PLY_SIZES[typ]
        signed = _PLY_DTYPES[ct].startswith("i")
        sizes = {3} if first else set()
        for f in range(first, count):  # rows after a non-triangle are shifted: walk them
            if pos + pre + cs > len(body):
                raise MeshError(f"truncated or corrupt face lists {where}: they run past the end of the file", path)
            k = int.from_bytes(body[pos + pre:pos + pre + cs], "little" if order == "<" else "big", signed=signed)
            if k < 3:
                raise MeshError(f"corrupt face lists {where}: a later list has length {k}", path)
            pos += row + (k - 3) * item
            sizes.add(k)
        if pos > len(body):
            raise MeshError(f"truncated or corrupt face lists {where}: they need {pos} bytes, the body has "
                            f"{len(body)}", path)
        if len(sizes) > 1:  # trimesh reads binary face lists of one fixed length only
            raise MeshError(f"binary PLY with faces of {len(sizes)} different sizes ({', '.join(map(str, sorted(sizes)[:4]))}"
                            " vertices) is not supported: convert it to ASCII PLY, OFF or OBJ", path)
        offset = pos
    return offset


def _check_ply(path: Path) -> None:
    """Check a PLY file before trimesh parses it: header syntax, header counts against
    the body (without allocating what the header claims), and for ASCII files numeric
    tokens and face indices in range."""
    with open(path, "rb") as fh:
        data = fh.read()
    fmt, elements, body_start = _ply_header(data, path)
    if len({name for name, _, _ in elements}) < len(elements):
        raise MeshError("PLY header declares an element twice", path)
    for name, count, props in elements:
        if not props:
            raise MeshError(f"PLY element {name!r} has no properties", path)
        if len({n for n, _, _ in props}) < len(props):
            raise MeshError(f"PLY element {name!r} declares a property twice", path)
        if name == "face" and _ply_face_list(props) is None:
            raise MeshError("PLY face element has no vertex index list", path)
    counts = {name: count for name, count, _ in elements}
    if "vertex" not in counts:
        raise MeshError("PLY header declares no vertex element", path)
    nv, nf = counts["vertex"], counts.get("face", 0)
    if nv == 0:
        raise MeshError("PLY header has 0 vertices", path)
    if nf == 0:
        raise MeshError("PLY header declares no faces (a point cloud is not a mesh)", path)
    vprops = next(props for name, _, props in elements if name == "vertex")
    if not {"x", "y", "z"} <= {n for n, _, _ in vprops}:
        raise MeshError("PLY vertex element lacks an x, y or z property", path)
    body = data[body_start:]
    if fmt != "ascii":
        need = 0
        for name, count, props in elements:
            row = 0
            fl = _ply_face_list(props) if name == "face" else None
            for i, (_, typ, ct) in enumerate(props):
                row += _PLY_SIZES[typ] if ct is None else _PLY_SIZES[ct] + (3 * _PLY_SIZES[typ] if i == fl else 0)
            need += count * row
        if len(body) < need:
            raise MeshError(f"truncated: header says {nv} vertices and {nf} faces (at least {need} bytes) "
                            f"but the file holds {len(body)} bytes after the header", path)
        exact = _ply_binary_size(body, fmt, elements, path)
        if exact is not None and len(body) > exact and body[exact:].strip():
            raise MeshError(f"header counts ({nv} vertices, {nf} faces) disagree with the body: "
                            f"{len(body) - exact} bytes after the last element", path)
        return
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError:
        raise MeshError("ASCII PLY body is not ASCII text", path) from None
    lines = [t for t in (ln.split() for ln in text.splitlines()) if t]
    total = sum(c for _, c, _ in elements)
    if len(lines) < total:
        raise MeshError(f"truncated: header says {nv} vertices and {nf} faces ({total} rows in all) "
                        f"but the body has {len(lines)} lines", path)
    pos = 0
    for name, count, props in elements:
        fl = _ply_face_list(props) if name == "face" else None
        for r, row in enumerate(lines[pos:pos + count]):
            try:
                _check_ply_row(row, props, name, r, fl, nv, path)
            except MeshError as exc:
                if len(lines) != total:  # the likelier cause: a wrong count shifted the rows
                    raise MeshError(f"header counts ({nv} vertices, {nf} faces) disagree with the body "
                                    f"({len(lines)} lines): {exc.problem}", path) from None
                raise
        pos += count
    if len(lines) > total:
        raise MeshError(f"header counts ({nv} vertices, {nf} faces) disagree with the body: "
                        f"{len(lines) - total} extra lines", path)


def _check_ply_row(row: list[str], props: list, element: str, r: int, face_list: int | None, nv: int,
                   path: Path) -> None:
    j = 0
    for i, (pname, typ, ct) in enumerate(props):
        integer = typ not in ("float", "float32", "double", "float64")
        if ct is None:
            if j >= len(row):
                raise MeshError(f"{element} {r} has {len(row)} values, too few for its {len(props)} properties", path)
            if not (_is_int(row[j]) if integer else _is_float(row[j])):
                raise MeshError(f"non-numeric {pname} {row[j][:20]!r} in {element} {r}", path)
            j += 1
            continue
        if j >= len(row) or not _is_int(row[j]) or int(row[j]) < 0:
            raise MeshError(f"bad list length in {element} {r}", path)
        k = int(row[j])
        items = row[j + 1:j + 1 + k]
        if len(items) < k or not all(_is_int(t) if integer else _is_float(t) for t in items):
            raise MeshError(f"{element} {r} is truncated or has non-numeric list entries", path)
        if i == face_list:
            if k < 3:
                raise MeshError(f"face {r} has {k} vertices", path)
            ints = [int(t) for t in items]
            if min(ints) < 0:
                raise MeshError(f"negative vertex index {min(ints)} in face {r}", path)
            if max(ints) >= nv:
                raise MeshError(f"face {r} has vertex index {max(ints)} out of range for {nv} vertices", path)
        j += 1 + k
    if j != len(row):
        raise MeshError(f"{element} {r} has {len(row) - j} values more than its properties", path)


def _check_obj(path: Path) -> None:
    """Check an OBJ file's ``v`` and ``f`` lines: numeric coordinates, integer face
    indices within the vertices (1-based, or negative = relative), at least one of each."""
    with open(path, "rb") as fh:
        data = fh.read()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise MeshError("OBJ file is not text", path) from None
    nv = nf = 0
    top = 0
    for lineno, line in enumerate(text.splitlines(), 1):
        t = line.split("#", 1)[0].split()
        if not t:
            continue
        if t[0] == "v":
            if len(t) < 4:
                raise MeshError(f"vertex on line {lineno} has {len(t) - 1} coordinates, expected 3", path)
            for x in t[1:4]:
                if not _is_float(x):
                    raise MeshError(f"non-numeric coordinate {x[:20]!r} on line {lineno}", path)
            nv += 1
        elif t[0] == "f":
            if len(t) < 4:
                raise MeshError(f"face on line {lineno} has {len(t) - 1} vertices, expected at least 3", path)
            for tok in t[1:]:
                s = tok.split("/", 1)[0]
                if not _is_int(s):
                    raise MeshError(f"non-integer vertex index {tok[:20]!r} on line {lineno}", path)
                i = int(s)
                if i == 0:
                    raise MeshError(f"vertex index 0 on line {lineno} (OBJ indices are 1-based)", path)
                if i < 0 and -i > nv:
                    raise MeshError(f"relative vertex index {i} on line {lineno} reaches before the first vertex",
                                    path)
                top = max(top, i)
            nf += 1
    if nv == 0:
        raise MeshError("no vertices ('v' lines)", path)
    if nf == 0:
        raise MeshError("no faces ('f' lines)", path)
    if top > nv:
        raise MeshError(f"face vertex index {top} out of range for {nv} vertices (1-based)", path)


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
    try:
        if suffix == ".off":
            _check_off_header(path)
        elif suffix == ".ply":
            _check_ply(path)
        elif suffix == ".obj":
            _check_obj(path)
    except OSError as exc:
        raise MeshError(f"cannot read the file ({exc.strerror or type(exc).__name__})", path) from None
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
