"""SHREC'16 Partial Matching of Deformable Shapes (Cosmo et al. 2016): CUTS and HOLES.

Layout (``shrec16/``): ``null/<class>.off`` full shapes; ``cuts/cuts_<class>_shape_<k>.off``
with ``.baryc_gt`` (and ``.baryc_gt_sym``); ``holes/holes_<class>_shape_<k>.off`` with
``.baryc_gt``. Ground truth: 1-based triangle of the null shape's file faces and
barycentric weights per partial vertex (see :func:`partialmatch.correspondence.read_baryc_gt`).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Iterator

from partialmatch.correspondence import read_baryc_gt
from partialmatch.errors import DatasetError
from partialmatch.io import read_mesh
from partialmatch.mesh import normalize_pair

_SUB = {"shrec16-cuts": "cuts", "shrec16-holes": "holes"}
_NAME = re.compile(r"^(cuts|holes)_(.+)_shape_(\d+)$")


def resolve_data_dir(dataset: str, data_dir) -> Path:
    from partialmatch.datasets import _find_layout

    return _find_layout(dataset, data_dir, "shrec16", ("null", _SUB[dataset]))


def parse_name(name: str) -> tuple[str, str, int]:
    """``cuts_cat_shape_3`` -> ``("cuts", "cat", 3)``."""
    m = _NAME.match(name)
    if not m:
        raise DatasetError(f"not a SHREC'16 shape name: {name!r} (expected <cuts|holes>_<class>_shape_<k>)")
    return m.group(1), m.group(2), int(m.group(3))


def list_pairs(dataset: str, folder: Path) -> list[str]:
    sub = _SUB[dataset]
    names = []
    for p in (folder / sub).glob(f"{sub}_*_shape_*.off"):
        try:
            kind, cls, k = parse_name(p.stem)
        except DatasetError:
            continue
        if kind == sub:
            names.append((cls, k, p.stem))
    if not names:
        raise DatasetError(f"no {sub}_<class>_shape_<k>.off files", folder / sub)
    return [n for _, _, n in sorted(names)]


def iter_pairs(dataset: str, folder: Path, names: list[str], normalize: bool) -> Iterator:
    from partialmatch.datasets import Pair

    sub = _SUB[dataset]
    fulls: dict[str, tuple] = {}          # class -> (raw full, normalised full, norm)
    for name in names:
        _, cls, _ = parse_name(name)
        if cls not in fulls:
            fpath = folder / "null" / f"{cls}.off"
            if not fpath.exists():
                raise DatasetError(f"null shape for class {cls!r} missing", fpath)
            raw = read_mesh(fpath, warn=False)
            fn, _, norm = normalize_pair(raw, raw) if normalize else (raw, None, None)
            fulls[cls] = (raw, fn, norm)
        raw, full, norm = fulls[cls]
        part = read_mesh(folder / sub / f"{name}.off", warn=False)
        gt = folder / sub / f"{name}.baryc_gt"
        if not gt.exists():
            raise DatasetError("ground-truth file missing", gt)
        corr = read_baryc_gt(gt, raw, part.n_original_vertices).restrict(part, raw)
        sym = gt.with_suffix(".baryc_gt_sym")
        corr_sym = (read_baryc_gt(sym, raw, part.n_original_vertices).restrict(part, raw)
                    if sym.exists() else None)
        if norm is not None:
            part = part.with_vertices(norm.apply(part.vertices))
        yield Pair(name=name, dataset=dataset, cls=cls, full=full, part=part, corr=corr, norm=norm,
                   corr_sym=corr_sym)
