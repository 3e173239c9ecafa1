"""Speed of the spectral operators: ours (:func:`partialmatch.geometry.compute_operators`,
:func:`~partialmatch.geometry.get_operators`) against a plain ``scipy.sparse.linalg.eigsh``.

For each mesh (the 8 SHREC'16 null shapes, area-normalised, and one larger mesh: the
SHREC'16 cat null shape subdivided once with trimesh, ~40k vertices):
    * ``lap_s``: building L and the mass (:func:`~partialmatch.geometry.laplacian`),
    * ``ours_s``: :func:`~partialmatch.geometry.generalized_eigenpairs` on it,
    * ``plain_s``: ``eigsh(L, k, M, sigma=-1e-8)`` on the same matrices (default
      tolerance, ARPACK's default start vector),
    * ``ratio = ours_s / plain_s`` (aim <= 1.2),
and, for the 10k-vertex cat, the time of :func:`~partialmatch.geometry.get_operators`
loading an existing cache entry (aim <= 50 ms). Each timing is the best of
``--repeat`` runs. Prints a table; writes ``<out>/operators_speed.json``.

    OMP_NUM_THREADS=2 OPENBLAS_NUM_THREADS=2 MKL_NUM_THREADS=2 \
        .venv/bin/python benchmarks/operators_speed.py --out out/
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from tqdm import tqdm

from partialmatch.cache import Cache
from partialmatch.datasets import resolve_data_dir
from partialmatch.geometry import generalized_eigenpairs, get_operators, laplacian
from partialmatch.io import read_mesh
from partialmatch.mesh import Mesh, normalize_area
from timing_compare import best_of


def _meshes(data_dir, shapes: list[str] | None, big: bool) -> list[Mesh]:
    folder = resolve_data_dir("shrec16-cuts", data_dir) / "null"
    names = shapes or sorted(p.stem for p in folder.glob("*.off"))
    out = [normalize_area(read_mesh(folder / f"{n}.off", warn=False))[0] for n in names]
    if big:
        import trimesh

        cat = read_mesh(folder / "cat.off", warn=False)
        v, f = trimesh.remesh.subdivide(cat.vertices, cat.faces)
        out.append(normalize_area(Mesh(v, f, name="cat-subdivided"))[0])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--out", default="out")
    ap.add_argument("--k", type=int, default=128)
    ap.add_argument("--repeat", type=int, default=1, help="best of this many runs per timing")
    ap.add_argument("--shapes", nargs="*", default=None, help="null shape names (default all 8)")
    ap.add_argument("--no-big", action="store_true", help="skip the subdivided ~40k-vertex mesh")
    args = ap.parse_args(argv)

    meshes = _meshes(args.data_dir, args.shapes, not args.no_big)
    rows = []
    for m in tqdm(meshes, desc="meshes", file=sys.stderr):
        t_lap, (L, mass) = best_of(args.repeat, lambda: laplacian(m))
        t_ours, (ev, _) = best_of(args.repeat, lambda: generalized_eigenpairs(L, mass, args.k))

        def plain():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return sla.eigsh(L, k=args.k, M=sp.diags(mass), sigma=-1e-8)

        t_plain, (ev_p, _) = best_of(args.repeat, plain)
        rows.append({"mesh": m.name, "n_verts": m.n_verts, "lap_s": t_lap, "ours_s": t_ours,
                     "plain_s": t_plain, "ratio": t_ours / t_plain,
                     "max_rel_eval_diff": float(np.max(np.abs(np.sort(ev_p) - ev)[1:] / np.sort(ev_p)[1:]))})

    cat = next((m for m in meshes if m.name == "cat"), meshes[0])
    with tempfile.TemporaryDirectory() as tmp:
        cache = Cache(tmp)
        get_operators(cat, args.k, cache=cache)                  # compute + save
        t_load, _ = best_of(max(args.repeat, 5), lambda: get_operators(cat, args.k, cache=cache))

    print(f"\n{'mesh':16s} {'n':>6s} {'lap s':>7s} {'ours s':>7s} {'plain s':>8s} {'ratio':>6s}")
    for r in rows:
        print(f"{r['mesh']:16s} {r['n_verts']:6d} {r['lap_s']:7.2f} {r['ours_s']:7.2f} {r['plain_s']:8.2f} {r['ratio']:6.2f}")
    print(f"cache load ({cat.name}, {cat.n_verts} vertices, k={args.k}): {1000 * t_load:.1f} ms")
    res = {"settings": {"k": args.k, "repeat": args.repeat,
                        "threads": {v: os.environ.get(v) for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")},
                        "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count()},
           "rows": rows, "cache_load_ms": 1000 * t_load, "cache_load_mesh": cat.name}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "operators_speed.json").write_text(json.dumps(res, indent=1))
    print(f"wrote {out / 'operators_speed.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
