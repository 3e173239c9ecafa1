"""Interleaved timing of the default pipeline: operators cached or computed, the
orientation search screened or not.

    OMP_NUM_THREADS=2 OPENBLAS_NUM_THREADS=2 MKL_NUM_THREADS=2 .venv/bin/python benchmarks/ab_timing.py \
        --searched-in docs/results/bench_shrec16_cuts_timing120.json --json docs/results/ab_timing.json

Each SHREC'16 CUTS pair (all 120, or ``--pairs FILE``, one name a line) is matched by
the default pipeline (the fold model that did not train on it, method ``lbo``) once per
variant, the variants one after another on the same pair, in an order that rotates
from pair to pair. This machine's speed drifts by up to 1.5× within minutes
(docs/status.md, "Seconds per pair"), so back-to-back runs of whole benchmarks cannot
measure a change of 10 %; interleaved on each pair, a drift falls on every variant
alike. Variants:

* ``cached``: operators (eigenpairs, gradient operators) from ``$PARTIALMATCH_CACHE``,
  as the benchmark runs them;
* ``computed``: the same with an empty cache made for this run, as on a user's first
  run: every part's operators are computed (a searched part's gradient operators once,
  since stop 33: each rotation's are the part's own), and each full shape's once, on its
  class's first pair, then read from that cache as a user matching many parts to one
  shape would;
* ``computed_own``: as ``computed`` (in another empty cache), but a searched part's
  gradient operators computed in each orientation tried, as until stop 32;
* ``own_gradients``: cached operators, each orientation's gradient operators read from
  the cache, as until stop 32;
* ``unscreened``: cached operators, the orientation search without its screen; only
  on the pairs the search searched in the run ``--searched-in`` (its rows' notes; on
  the others the two variants run the same code);
* ``torch``: cached operators, the similarity passes in torch (MKL on the CPU), as
  until stop 25, where ``cached`` runs them in numpy (OpenBLAS; stop 26);
* ``stop25``: as ``torch``, and the orientation search's feature passes one at a time
  between its similarity passes, as until stop 25, where ``cached`` groups them
  (``matching._rotated_features``): stop 25's code path, on the same operators
  (but for the spreading, this stop's; see ``stop26``);
* ``stop26``: cached operators, partial-to-full spreading with 32 landmarks in two
  rounds, the default until stop 26 (stop 27: 64 in three rounds), without re-posing;
* ``stop27``: cached operators, without test-time re-posing (``RePose``, stop 28);
* ``stop28``: cached operators, each graph-distance row computed by every call that
  asks for it, and the nearest-signature search's arg-min by torch, as until stop 28,
  where ``cached`` computes each row once per pair (``geometry.GraphDistances``) and
  takes numpy's arg-min (``fmaps.nearest_rows``; stop 29);
* ``stop29``: cached operators, the spreading's nearest-signature search in float64, as
  until stop 29, where ``cached`` does it in float32 (``SpreadConfig.precision``, stop 30);
* ``stop31``: cached operators, the orientation search's own spreading (which ranks its
  candidates) in float64, as until stop 31, where ``cached`` runs it in float32
  (``OrientationSearch.spread``, stop 32);
* ``stop32``: cached operators, the full shape's feature pass run for every pair, as
  until stop 32, where ``cached`` keeps the last full shape's features for the next
  pair on it (``PartialMatcher(keep_full_shape=True)``, stop 33), and each
  orientation's gradient operators read from the cache;
* ``numpy_product``: cached operators, the nearest-signature search's products in numpy
  (OpenBLAS), where ``cached`` takes them in torch (MKL), as stop 37 first had it. The
  run ``ab_timing_stop37.json`` was of commit 9b3cf63, whose default (``cached``) had the
  numpy product and whose ``stop36`` variant the torch one; the torch product took
  0.982× in median, so stop 37 went back to it;
* ``stop37``: cached operators, every graph-distance row computed in this process and
  each similarity block's maxima sought in one thread, as until stop 37, where
  ``cached`` computes about half of the rows in a second process
  (``PartialMatcher(distance_worker=True)``, :class:`partialmatch.geometry.DistanceWorker`)
  and seeks the maxima in two threads (``anchors.block_maxima``; both stop 38).

The variants of stops 26 to 29 spread in float64, the orientation search's spreading
too, as those stops did. The variants of earlier stops run the full shape's feature
pass for every pair, get each orientation's gradient operators, compute every
graph-distance row in this process and seek the similarity maxima in one thread (the
others keep the features, only ``own_gradients`` and ``computed_own`` get the gradients
per orientation, and only ``stop37`` computes the rows here and seeks the maxima in one
thread).

``--variants`` picks some (default: ``cached,computed,unscreened``; ``cached`` is
always run, as the reference).

Since stop 39 the script, like the ``partialmatch`` command, shortens the thread
libraries' spin-waits (:func:`partialmatch.threads.short_thread_waits`) unless
``--default-waits`` is given; the variables are read when numpy loads, so every
variant of a run has the same ones (``benchmarks/thread_waits.py`` compares them).

Prints and saves each variant's mean seconds per pair (and per stage), its mean over
the searched and the other pairs, the median ratio to ``cached``, on how many pairs
its IoU equals ``cached``'s, and the size of the computed variants' caches (of an
uninterrupted run). Run it with the machine to itself. Each finished pair is
kept beside ``--json`` (``.partial.jsonl``) and skipped when the script is run again
with the same settings: a pair's variants are always timed together.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import sys
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

from partialmatch.threads import short_thread_waits

if "--default-waits" not in sys.argv:
    short_thread_waits()        # before numpy loads, as the partialmatch command does (stop 39)

import numpy as np  # noqa: E402


@contextlib.contextmanager
def replaced(value, *where):
    """Inside the block each ``(module, attribute)`` of ``where`` is ``value``."""
    saved = [getattr(m, a) for m, a in where]
    for m, a in where:
        setattr(m, a, value)
    try:
        yield
    finally:
        for (m, a), old in zip(where, saved):
            setattr(m, a, old)


@contextlib.contextmanager
def torch_similarity():
    """Inside the block the similarity passes run in torch on the CPU, as until stop 25
    (``anchors._similarity_stats_torch``), for every caller of ``similarity_stats``."""
    import partialmatch.anchors as anchors
    import partialmatch.matching as matching

    def in_torch(F_full, F_part, normalize=True, tau=1.0, chunk_bytes=256 * 2 ** 20, with_mass=True):
        Ff, Fp = anchors._prepare(F_full, normalize), anchors._prepare(F_part, normalize)
        return anchors._similarity_stats_torch(Ff, Fp, tau, chunk_bytes, with_mass)

    with replaced(in_torch, (anchors, "similarity_stats"), (matching, "similarity_stats")):
        yield


@contextlib.contextmanager
def one_pass_at_a_time():
    """Inside the block the orientation search computes each orientation's features just
    before its similarity pass, as until stop 25 (no groups)."""
    import functools

    import partialmatch.matching as matching

    with replaced(functools.partial(matching._rotated_features, group_bytes=0), (matching, "_rotated_features")):
        yield


@contextlib.contextmanager
def stop25_code():
    """The similarity passes in torch and the feature passes one at a time."""
    with torch_similarity(), one_pass_at_a_time():
        yield


@contextlib.contextmanager
def stop28_code():
    """Inside the block ``geometry.GraphDistances`` keeps no rows, so each call computes
    every row it asks for (the edge graph is still built once per pair and mesh, a few
    milliseconds), ``fmaps.nearest_rows`` takes torch's arg-min and the similarity
    blocks' maxima are sought in one thread: stop 28's code."""
    import partialmatch.fmaps as fmaps
    import partialmatch.matching as matching
    from partialmatch.geometry import GraphDistances

    from timing_compare import torch_argmin_nearest

    init = GraphDistances.__init__

    def keeping_none(self, mesh, **_):
        init(self, mesh, max_bytes=0)

    with replaced(keeping_none, (GraphDistances, "__init__")), one_thread_maxima(), \
            replaced(torch_argmin_nearest, (fmaps, "nearest_rows"), (matching, "nearest_rows")):
        yield


@contextlib.contextmanager
def numpy_product():
    """Inside the block ``fmaps.nearest_rows`` takes each block's product in numpy
    (OpenBLAS), as stop 37 first had it, where the current code takes it in torch (MKL)."""
    import partialmatch.fmaps as fmaps
    import partialmatch.matching as matching

    from timing_compare import numpy_product_nearest

    with replaced(numpy_product_nearest, (fmaps, "nearest_rows"), (matching, "nearest_rows")):
        yield


@contextlib.contextmanager
def one_thread_maxima():
    """Inside the block each similarity block's maxima are sought in one thread, as until
    stop 37 (``anchors.block_maxima`` without its pool)."""
    import partialmatch.anchors as anchors

    with replaced(lambda S, pool=None: anchors._block_maxima(S), (anchors, "block_maxima")):
        yield


def own_gradients(checkpoint: str):
    """:class:`~partialmatch.matching.NetworkFeatures` whose calls take no gradient
    operators, so that the orientation search gets each orientation's own (through the
    cache), as until stop 32."""
    from partialmatch.matching import NetworkFeatures

    class OwnGradients(NetworkFeatures):
        takes_gradients = False

    return OwnGradients(checkpoint)


@dataclass(frozen=True)
class Variant:
    """What one variant runs: the matcher's orientation search, spreading and re-posing,
    the cache root (``None``: ``$PARTIALMATCH_CACHE``), the context the pair runs in,
    whether the matcher keeps the full shape's features (stop 33), whether a searched
    part's gradient operators are got once (stop 33) or in each orientation, and whether
    a second process computes half of the graph-distance rows (stop 38)."""

    orientation: object
    spread: object
    repose: object
    root: str | None = None
    context: object = contextlib.nullcontext
    keep_full_shape: bool = True
    gradients_once: bool = True
    distance_worker: bool = True


def folder_bytes(root: str) -> int:
    """The bytes of the files under ``root``."""
    return sum(p.stat().st_size for p in Path(root).rglob("*") if p.is_file())


@contextlib.contextmanager
def cache_at(root: str | None):
    """``$PARTIALMATCH_CACHE`` set to ``root`` inside the block (unchanged for ``None``)."""
    old = os.environ.get("PARTIALMATCH_CACHE")
    if root is not None:
        os.environ["PARTIALMATCH_CACHE"] = root
    try:
        yield
    finally:
        if root is not None:
            if old is None:
                os.environ.pop("PARTIALMATCH_CACHE", None)
            else:
                os.environ["PARTIALMATCH_CACHE"] = old


def summarise(rows: list[dict], variants: list[str]) -> dict:
    """Per variant, over the rows that ran it (a variant that ran on none is left out):
    ``timing_compare.timing_stats`` against ``cached`` on the same pairs, and ``stages``
    (mean seconds per stage)."""
    from timing_compare import timing_stats

    out = {}
    for v in variants:
        rs = [r for r in rows if v in r]
        if not rs:
            continue
        stages = sorted({k for r in rs for k in r[v]["stage_seconds"]})
        out[v] = {**timing_stats([r[v]["seconds"] for r in rs], [r["cached"]["seconds"] for r in rs],
                                 [r["searched"] for r in rs], [r[v]["iou"] for r in rs],
                                 [r["cached"]["iou"] for r in rs]),
                  "stages": {k: float(np.mean([r[v]["stage_seconds"].get(k, 0.0) for r in rs])) for k in stages}}
    return out


def main() -> None:
    import torch
    from tqdm import tqdm

    from partialmatch.anchors import SpreadConfig
    from partialmatch.bench import (BenchConfig, append_row, checkpoint_for_pair, finished_rows, run_pair,
                                    write_result)
    from partialmatch.datasets import list_pairs, load_pairs, read_name_lines
    from partialmatch.geometry import WorkerSlot
    from partialmatch.matching import DEFAULT_ORIENTATION, DEFAULT_REPOSE, NetworkFeatures, PartialMatcher
    from partialmatch.training import default_split_path, read_split

    from timing_compare import searched

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--searched-in", required=True, help="a bench JSON of shrec16-cuts: which pairs are searched")
    ap.add_argument("--pairs", default=None, help="only these pairs (one name a line)")
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--variants", default="cached,computed,unscreened",
                    help="of cached, computed, computed_own, own_gradients, unscreened, torch, stop25, stop26, stop27, "
                         "stop28, stop29, stop31, stop32, numpy_product, stop37 (cached always runs)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--default-waits", action="store_true",
                    help="the thread libraries' own spin limits, as until stop 39 (partialmatch.threads)")
    args = ap.parse_args()

    torch.set_num_threads(args.threads)
    ref = json.loads(open(args.searched_in).read())
    is_searched = {r["name"]: searched(r, "lbo") for r in ref["pairs"] if "lbo" in r["methods"]}
    names = read_name_lines(args.pairs, 1, "pair-name list") if args.pairs else list_pairs("shrec16-cuts",
                                                                                          args.data_dir)
    empty, empty_own = (tempfile.mkdtemp(prefix="partialmatch-ab-cache-") for _ in range(2))
    spread, spread64 = SpreadConfig(), SpreadConfig(precision="float64")
    search64 = DEFAULT_ORIENTATION.with_spread_precision("float64")
    now = Variant(DEFAULT_ORIENTATION, spread, DEFAULT_REPOSE)
    before33 = dict(keep_full_shape=False, gradients_once=False, distance_worker=False,    # earlier stops' code
                    context=one_thread_maxima)
    every = {"cached": now,
             "computed": replace(now, root=empty),
             "computed_own": replace(now, root=empty_own, gradients_once=False),
             "own_gradients": replace(now, gradients_once=False),
             "unscreened": replace(now, orientation=replace(DEFAULT_ORIENTATION, screen=None, screen_keep=None)),
             "torch": replace(now, **{**before33, "context": torch_similarity}),
             "stop25": replace(now, **{**before33, "context": stop25_code}),
             "stop26": Variant(search64, SpreadConfig(landmarks=32, rounds=2, precision="float64"), None, **before33),
             "stop27": Variant(search64, spread64, None, **before33),
             "stop28": Variant(search64, spread64, DEFAULT_REPOSE, **{**before33, "context": stop28_code}),
             "stop29": Variant(search64, spread64, DEFAULT_REPOSE, **before33),
             "stop31": Variant(search64, spread, DEFAULT_REPOSE, **before33),
             "stop32": replace(now, **before33),
             "numpy_product": replace(now, context=numpy_product),
             "stop37": replace(now, distance_worker=False, context=one_thread_maxima)}   # = before33's last two
    asked = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = sorted(set(asked) - set(every))
    if unknown:
        raise SystemExit(f"unknown variant(s) {', '.join(unknown)} (use {', '.join(every)})")
    variants = {v: every[v] for v in every if v == "cached" or v in asked}
    config = BenchConfig(methods=("lbo",), geodesic_samples=0)
    split = read_split(default_split_path())
    matchers: dict[tuple[str, str], PartialMatcher] = {}
    slots: dict[str, WorkerSlot] = {}
    settings = {"threads": args.threads, "variants": list(variants), "searched_in": args.searched_in,
                "waits": "default" if args.default_waits else "short"}
    partial, done = finished_rows(args.json, True, settings=settings)
    rows = [done[n] for n in names if n in done]
    todo = [n for n in names if n not in done]
    for pair in tqdm(load_pairs("shrec16-cuts", args.data_dir, names=todo) if todo else [], total=len(todo),
                     desc="pairs"):
        n = names.index(pair.name)
        ckpt = checkpoint_for_pair("shrec16-cuts", pair.name, None, split)
        row = {"name": pair.name, "searched": bool(is_searched.get(pair.name, False))}
        todo = [v for v in variants if v != "unscreened" or row["searched"]]
        for v in todo[n % len(todo):] + todo[:n % len(todo)]:
            var = variants[v]
            if (ckpt, v) not in matchers:
                net = NetworkFeatures(ckpt) if var.gradients_once else own_gradients(ckpt)
                slots.setdefault(v, WorkerSlot(var.distance_worker))    # a variant's matchers share one
                matchers[ckpt, v] = PartialMatcher(net, orientation=var.orientation, spread=var.spread,
                                                   repose=var.repose, keep_full_shape=var.keep_full_shape,
                                                   distance_worker=slots[v])
            with cache_at(var.root), var.context():
                res = run_pair(pair, {"net": matchers[ckpt, v], "wks": None}, config)["methods"]["lbo"]
            row[v] = {k: res[k] for k in ("seconds", "stage_seconds", "iou")}
        rows.append(row)
        append_row(partial, row, settings)
    order = {n: i for i, n in enumerate(names)}
    rows.sort(key=lambda r: order[r["name"]])
    cache_bytes = {v: folder_bytes(root) for v, root in (("computed", empty), ("computed_own", empty_own))
                   if v in variants}
    for root in (empty, empty_own):                      # the computed variants' caches
        shutil.rmtree(root, ignore_errors=True)
    summary = summarise(rows, list(variants))
    for v, s in summary.items():
        print(f"{v:<11} {s['pairs']:4d} pairs  {s['mean']:6.2f} s/pair  searched {s['mean_searched']:6.2f}  "
              f"others {s['mean_unsearched']:5.2f}  median ratio to cached {s['ratio_median']:.3f}  "
              f"IoU as cached on {s['same_iou']}  stages " +
              ", ".join(f"{k} {x:.2f}" for k, x in s["stages"].items()))
    for v, n in cache_bytes.items():      # a resumed run's cache holds only the pairs of its last invocation
        print(f"{v}: its cache took {n / 2 ** 20:.0f} MiB")
    if args.json:
        write_result(args.json, {"threads": args.threads, "waits": settings["waits"], "summary": summary,
                                 "cache_bytes": cache_bytes, "rows": rows})


if __name__ == "__main__":
    main()
