"""PFARM (Attaiki et al., DPFM, 3DV 2021): partial humans against the SMPL shape.

Layout (``pfarm/``): ``shapes/<name>.off`` (partial and full shapes) and
``maps/<partial>_<full>.map`` (one 0-based full vertex index per partial vertex,
-1 = no match; see :func:`partialmatch.correspondence.read_map`). A map file's stem
is split at the underscore where both ``shapes/<partial>.off`` and
``shapes/<full>.off`` exist.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

from partialmatch.correspondence import read_map
from partialmatch.errors import DatasetError
from partialmatch.io import read_mesh
from partialmatch.mesh import normalize_pair

UP_AXIS = 1                   # SMPL and the PFARM scans stand along y (SHREC'16: z)


def resolve_data_dir(dataset: str, data_dir) -> Path:
    from partialmatch.datasets import _find_layout

    return _find_layout(dataset, data_dir, "pfarm", ("shapes", "maps"))


def _split(folder: Path, stem: str) -> tuple[str, str] | None:
    parts = stem.split("_")
    for i in range(1, len(parts)):
        a, b = "_".join(parts[:i]), "_".join(parts[i:])
        if (folder / "shapes" / f"{a}.off").exists() and (folder / "shapes" / f"{b}.off").exists():
            return a, b
    return None


def _index(folder: Path) -> dict[str, tuple[str, Path]]:
    """partial name -> (full name, map path)."""
    out = {}
    for p in sorted((folder / "maps").glob("*.map")):
        s = _split(folder, p.stem)
        if s is not None:
            out[s[0]] = (s[1], p)
    if not out:
        raise DatasetError("no <partial>_<full>.map files whose two shapes exist in shapes/", folder / "maps")
    return out


def list_pairs(dataset: str, folder: Path) -> list[str]:
    return sorted(_index(folder))


def iter_pairs(dataset: str, folder: Path, names: list[str], normalize: bool) -> Iterator:
    from partialmatch.datasets import Pair

    index = _index(folder)
    fulls: dict[str, tuple] = {}
    for name in names:
        full_name, mpath = index[name]
        if full_name not in fulls:
            raw = read_mesh(folder / "shapes" / f"{full_name}.off", warn=False)
            fn, _, norm = normalize_pair(raw, raw) if normalize else (raw, None, None)
            fulls[full_name] = (raw, fn, norm)
        raw, full, norm = fulls[full_name]
        part = read_mesh(folder / "shapes" / f"{name}.off", warn=False)
        corr = read_map(mpath, raw.n_original_vertices, part.n_original_vertices).restrict(part, raw)
        if norm is not None:
            part = part.with_vertices(norm.apply(part.vertices))
        yield Pair(name=name, dataset=dataset, cls="human", full=full, part=part, corr=corr, norm=norm)
