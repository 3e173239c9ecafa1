"""Partial-to-partial pairs of SHREC'16 CUTS shapes (CP2P-style): pair lists, and the
``"cp2p"`` training data set for fine-tuning a feature extractor on two partial shapes.

Pair lists are text files, one pair a line: two shape names separated by whitespace;
``#`` starts a comment; blank lines are skipped (:func:`read_pair_list`). The shipped
lists (``partialmatch/splits/cp2p_seed0_{train,test}.txt``) are made by
:func:`partialmatch.p2p.make_pairs`.

Data set ``"cp2p"``: pair ``<a>+<b>`` for every line ``a b`` of the shipped TRAINING list
whose two shapes lie in one fold of the CUTS split (``splits/shrec16_cuts_seed0.txt``;
that fold is the pair's, :func:`default_split`, so a model fine-tuned with ``--fold F``
never sees a shape of fold F). ``part`` is shape ``a``, ``full`` is shape ``b`` (itself
partial), both in the SHREC'16 normalisation (the null shape centred, of area 1; the
two in one frame). Ground truth ``a -> b``
(:func:`partialmatch.correspondence.partial_to_partial`): the vertices of ``a`` in the
overlap (:func:`partialmatch.correspondence.overlap_masks`) map to the vertex of ``b``
whose ground-truth point on the null shape is nearest; the others are unmatched, and
the training loss ignores them.

Data set ``"cp2p-all"``: the same for EVERY line of the training list (240 pairs), also
the pairs whose two shapes lie in different CUTS folds. It has no fold structure (a
pair's "fold" is its first shape's, for bookkeeping only), so it is for ``--fold all``
only (:func:`check_fold`; :func:`partialmatch.training.train` refuses other folds): the one-model CP2P
protocol, whose train/test split is by pairs (docs/p2p.md).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Iterator

from partialmatch.errors import DatasetError
from partialmatch.io import atomic_path

SPLITS_DIR = Path(__file__).resolve().parent.parent / "splits"
TRAIN_LIST = "cp2p_seed0_train.txt"


def read_pair_list(path: str | os.PathLike) -> list[tuple[str, str]]:
    """Read a pair list: ``[(name1, name2), ...]`` in file order.

    Raises:
        DatasetError: the file is missing, or a line (after removing a ``#`` comment)
            is neither blank nor exactly two names, or pairs a shape with itself; the
            message names the file and line.
    """
    from partialmatch.datasets import read_name_lines

    return read_name_lines(path, 2, "pair list")


def write_pair_list(path: str | os.PathLike, pairs: Iterable[tuple[str, str]], header: str = "") -> Path:
    """Write a pair list (atomically); ``header`` lines become ``#`` comments."""
    path = Path(path)
    lines = [f"# {h}" for h in header.splitlines()] + [f"{a} {b}" for a, b in pairs]
    with atomic_path(path) as tmp:
        Path(tmp).write_text("\n".join(lines) + "\n")
    return path


def default_pair_list(split: str = "test", seed: int = 0) -> Path:
    """The shipped list ``splits/cp2p_seed{seed}_{split}.txt`` (``split``: train, test, test_fold0, ...)."""
    return SPLITS_DIR / f"cp2p_seed{seed}_{split}.txt"


def resolve_data_dir(dataset: str, data_dir) -> Path:
    from partialmatch.datasets import shrec16

    return shrec16.resolve_data_dir("shrec16-cuts", data_dir)


def _cuts_split() -> dict[str, int]:
    from partialmatch.training import default_split_path, read_split

    return read_split(default_split_path())


def list_pairs(dataset: str, folder: Path) -> list[str]:
    split = _cuts_split()
    return [f"{a}+{b}" for a, b in read_pair_list(SPLITS_DIR / TRAIN_LIST)
            if dataset == "cp2p-all" or (a in split and b in split and split[a] == split[b])]


def check_fold(dataset: str, fold) -> None:
    """``cp2p-all`` mixes shapes of different CUTS folds: holding out one would leak it."""
    if dataset == "cp2p-all" and str(fold) != "all":
        raise DatasetError("data set cp2p-all mixes shapes of different CUTS folds: train it with --fold all "
                           "(per-fold models: --dataset cp2p)")


def default_split(names: list[str]) -> dict[str, int]:
    """Each pair's fold: the CUTS fold both its shapes lie in (``cp2p-all``: its first
    shape's; that data set is only trained with ``--fold all``)."""
    split = _cuts_split()
    return {n: split[n.split("+", 1)[0]] for n in names}


def iter_pairs(dataset: str, folder: Path, names: list[str], normalize: bool) -> Iterator:
    from partialmatch.correspondence import overlap_masks, partial_to_partial
    from partialmatch.datasets import Pair, shrec16

    halves = [name.partition("+") for name in names]
    bad = [n for n, (_, sep, _) in zip(names, halves) if not sep]
    if bad:
        raise DatasetError(f"not a cp2p pair name: {bad[0]!r} (expected <shape a>+<shape b>)")
    # every shape read once (a shape is in several pairs), in the SHREC'16 order
    wanted = {s for a, _, b in halves for s in (a, b)}
    order = shrec16.list_pairs("shrec16-cuts", folder)
    shapes = {p.name: p for p in shrec16.iter_pairs("shrec16-cuts", folder, [n for n in order if n in wanted], normalize)}
    missing = sorted(wanted - set(shapes))
    if missing:
        raise DatasetError(f"unknown SHREC'16 CUTS shape name(s): {', '.join(missing[:5])}", folder)
    for name, (a, _, b) in zip(names, halves):
        pa, pb = shapes[a], shapes[b]
        if pa.cls != pb.cls:
            raise DatasetError(f"{a} and {b} are of different classes: no common null shape")
        o1, _ = overlap_masks(pa.full, pa.part, pa.corr, pb.part, pb.corr, regions=(pa.gt_region(), pb.gt_region()))
        corr = partial_to_partial(pa.full, pa.corr, pb.corr, o1)
        yield Pair(name=name, dataset=dataset, cls=pa.cls, full=pb.part, part=pa.part, corr=corr, norm=pa.norm)
