"""Benchmark data sets: where they live and how to iterate their pairs.

The data folder is found through a setting, never a fixed path: an explicit
``--data-dir``, else the ``PARTIAL_DATA_DIR`` environment variable, else
``../shared/data`` relative to the working directory when it exists.

Data sets (``dataset`` argument; aliases in brackets):
    * ``"shrec16-cuts"`` (``cuts``) and ``"shrec16-holes"`` (``holes``): SHREC'16
      partial shapes against their class's null shape (:mod:`.shrec16`).
    * ``"pfarm"``: PFARM partial humans against the SMPL shape (:mod:`.pfarm`).
    * ``"synthetic"``: cuts of re-posed articulated shapes the code builds itself
      (:mod:`.synthetic`; needs no data folder).
    * ``"faust-cuts"``: plane cuts of FAUST humans against another FAUST human (:mod:`.faust`).
    * ``"cp2p"``: two partial SHREC'16 CUTS shapes of the CP2P-style training list, for
      fine-tuning on partial-to-partial pairs (:mod:`.cp2p`); ``"cp2p-all"``: every pair
      of that list, for one model trained with ``--fold all``.

``data_dir`` may be the data root (holding ``shrec16/`` or ``pfarm/``) or a folder
laid out like one data set (``null/ cuts/ holes/`` or ``shapes/ maps/``).

Order of :func:`load_pairs` / :func:`list_pairs` (fixed): SHREC'16 sorted by class
name, then by the numeric shape id (``cuts_cat_shape_1, _2, ..., _15, cuts_centaur_shape_1``);
PFARM sorted by partial-shape name.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from partialmatch.correspondence import Correspondence, gt_region
from partialmatch.errors import DatasetError
from partialmatch.mesh import Mesh, PairNormalization, vertex_areas

ENV_VAR = "PARTIAL_DATA_DIR"

#: data set name -> module of this package that loads it
DATASETS = {"shrec16-cuts": "shrec16", "shrec16-holes": "shrec16", "pfarm": "pfarm", "synthetic": "synthetic",
            "faust-cuts": "faust", "cp2p": "cp2p", "cp2p-all": "cp2p"}
ALIASES = {"cuts": "shrec16-cuts", "holes": "shrec16-holes", "shrec16_cuts": "shrec16-cuts",
           "shrec16_holes": "shrec16-holes"}


def data_root(explicit: str | os.PathLike | None = None) -> Path | None:
    """The folder holding ``shrec16/``, ``pfarm/``, ``faust/``, or ``None`` if not found."""
    for cand in (explicit, os.environ.get(ENV_VAR), Path.cwd().parent / "shared" / "data", Path.cwd() / "../shared/data"):
        if cand and Path(cand).is_dir():
            return Path(cand).resolve()
    return None


@dataclass(eq=False)
class Pair:
    """One partial-to-full benchmark pair.

    Attributes:
        name: the partial shape's name (file stem), e.g. ``cuts_cat_shape_1``.
        dataset: ``"shrec16-cuts"``, ``"shrec16-holes"`` or ``"pfarm"``.
        cls: the shape class (``"cat"``, ...; ``"human"`` for PFARM).
        full: the full shape (cleaned; normalised when loaded with ``normalize=True``).
        part: the partial shape (same).
        corr: ground-truth correspondence part -> full on the cleaned meshes.
        norm: the pair normalisation applied to both shapes (``None`` if not normalised).
        corr_sym: the left-right symmetric ground truth where the data set has one
            (SHREC'16 CUTS ``.baryc_gt_sym``), else ``None``.
    """

    name: str
    dataset: str
    cls: str
    full: Mesh
    part: Mesh
    corr: Correspondence
    norm: PairNormalization | None = None
    corr_sym: Correspondence | None = None
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def gt_region(self, method: str = "geometric", tol: float | None = None) -> np.ndarray:
        """``(n_full,)`` bool ground-truth region (see :func:`partialmatch.correspondence.gt_region`), cached."""
        key = ("gt", method, tol)
        if key not in self._cache:
            self._cache[key] = gt_region(self.full, self.part, self.corr, method=method, tol=tol)
        return self._cache[key]

    @property
    def full_areas(self) -> np.ndarray:
        """``(n_full,)`` lumped vertex areas of the full shape."""
        if "full_areas" not in self._cache:
            self._cache["full_areas"] = vertex_areas(self.full.vertices, self.full.faces)
        return self._cache["full_areas"]

    def __repr__(self) -> str:
        return f"Pair({self.name!r}, {self.dataset}, full={self.full.n_verts}, part={self.part.n_verts})"


def canonical_dataset(dataset: str) -> str:
    """The canonical data set name; raises :class:`DatasetError` for an unknown one."""
    d = ALIASES.get(dataset.lower(), dataset.lower())
    if d not in DATASETS:
        raise DatasetError(f"unknown data set {dataset!r} (use one of {', '.join(sorted(DATASETS))})")
    return d


def _module(dataset: str):
    d = canonical_dataset(dataset)
    return d, importlib.import_module(f"{__name__}.{DATASETS[d]}")


def resolve_data_dir(dataset: str, data_dir: str | os.PathLike | None = None) -> Path:
    """The folder with ``dataset``'s layout, found under ``data_dir`` (or the data root).

    Raises:
        DatasetError: no data folder found, or it lacks the layout.
    """
    d, mod = _module(dataset)
    return mod.resolve_data_dir(d, data_dir)


def read_name_lines(path: str | os.PathLike, per_line: int = 1, what: str = "name list") -> list:
    """Read a text file of names, ``per_line`` on each line separated by whitespace;
    ``#`` starts a comment, blank lines are skipped. Returns the names in file order:
    ``[name, ...]`` for one a line, else ``[(name, ...), ...]``.

    Raises:
        DatasetError: the file is missing or not text, a line holds another number of
            names, or one name twice; the message names the file (as ``what``) and line.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{what} not found", path)
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise DatasetError(f"{what} is not text", path) from None
    out = []
    for i, line in enumerate(text.splitlines(), 1):
        tok = line.split("#", 1)[0].split()
        if not tok:
            continue
        if len(tok) != per_line:
            expected = "one name" if per_line == 1 else f"{per_line} names separated by whitespace"
            raise DatasetError(f"line {i}: expected {expected}, got {line.strip()!r}", path)
        if len(set(tok)) < len(tok):
            raise DatasetError(f"line {i}: a shape paired with itself ({line.strip()})", path)
        out.append(tok[0] if per_line == 1 else tuple(tok))
    return out


def list_pairs(dataset: str, data_dir: str | os.PathLike | None = None) -> list[str]:
    """The pair names of ``dataset`` in the fixed order (see module docstring)."""
    d, mod = _module(dataset)
    return mod.list_pairs(d, mod.resolve_data_dir(d, data_dir))


def load_pairs(dataset: str, data_dir: str | os.PathLike | None = None, names: list[str] | None = None,
               limit: int | None = None, normalize: bool = True) -> Iterator[Pair]:
    """Iterate the pairs of ``dataset`` in the fixed order.

    Args:
        names: only these pairs (kept in the fixed order); an unknown name raises.
        limit: at most this many pairs (after ``names``).
        normalize: scale both shapes of a pair by :func:`partialmatch.mesh.normalize_pair`
            (full shape centred, total area 1).

    Full shapes are read once per call (shared by the pairs of a class). Meshes are
    read with ``warn=False``; repairs and notes are in ``Mesh.problems``.

    Raises:
        DatasetError: missing folder/layout, unknown name, missing ground-truth file.
        MeshError, CorrespondenceError: an unreadable file.
    """
    d, mod = _module(dataset)
    folder = mod.resolve_data_dir(d, data_dir)
    all_names = mod.list_pairs(d, folder)
    if names is not None:
        wanted = list(dict.fromkeys(names))
        unknown = sorted(set(wanted) - set(all_names))
        if unknown:
            raise DatasetError(f"unknown pair name(s) for {d}: {', '.join(unknown[:5])}", folder)
        keep = set(wanted)
        all_names = [n for n in all_names if n in keep]
    if limit is not None:
        all_names = all_names[: max(int(limit), 0)]
    return mod.iter_pairs(d, folder, all_names, normalize)


def default_split(dataset: str, names: list[str]) -> dict[str, int] | None:
    """The data set's own fold per pair name where it defines one (``cp2p``: the CUTS
    fold of the pair's shapes), else ``None``."""
    _, mod = _module(dataset)
    own = getattr(mod, "default_split", None)
    return own(names) if own else None


def training_names(dataset: str, data_dir: str | os.PathLike | None = None) -> list[str]:
    """The pairs of ``dataset`` that may be added to another data set's training
    (``train --extra``): the data set's own rule where it has one (``faust-cuts``: the
    pairs that share no shape with its validation pairs or with PFARM), else all."""
    names = list_pairs(dataset, data_dir)
    own = getattr(_module(dataset)[1], "training_names", None)
    return own(names) if own else names


def up_axis(dataset: str) -> int | None:
    """The axis ``dataset``'s shapes stand along where it says (``faust-cuts``, ``pfarm``: 1 = y), else
    ``None`` (the training's default up axis, z, as SHREC'16's)."""
    return getattr(_module(dataset)[1], "UP_AXIS", None)


def check_fold(dataset: str, fold: int | str) -> None:
    """Raise :class:`DatasetError` if ``dataset`` cannot hold out ``fold`` (``cp2p-all``
    has no fold structure: ``fold="all"`` only). Data sets without such a rule accept any."""
    d, mod = _module(dataset)
    own = getattr(mod, "check_fold", None)
    if own:
        own(d, fold)


def load_pair(dataset: str, name: str, data_dir: str | os.PathLike | None = None, normalize: bool = True) -> Pair:
    """One pair by name."""
    return next(iter(load_pairs(dataset, data_dir, names=[name], normalize=normalize)))


def _find_layout(dataset: str, data_dir, subdir: str, required: tuple[str, ...]) -> Path:
    """Shared by the loaders: ``data_dir/subdir`` or ``data_dir`` itself with the ``required`` sub-folders."""
    root = data_root(data_dir) if data_dir is None else Path(data_dir)
    if root is None:
        raise DatasetError(f"no data folder found for {dataset}: pass --data-dir or set {ENV_VAR} "
                           f"to the folder holding {subdir}/")
    if not root.is_dir():
        raise DatasetError("data folder does not exist", root)
    for cand in (root / subdir, root):
        if all((cand / r).is_dir() for r in required):
            return cand.resolve()
    raise DatasetError(f"not a {dataset} data folder: expected {subdir}/ or the sub-folders "
                       f"{', '.join(r + '/' for r in required)}", root)
