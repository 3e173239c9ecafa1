"""Time and peak memory of the pipeline on one large mesh (issue 7: up to 200k vertices).

The mesh: ``--n-verts`` points on a Fibonacci spiral of the unit sphere,
triangulated by their convex hull (a closed, even mesh with exactly that many
vertices), with smooth bumps so that no eigenvalue is multiple (as on a scan);
``--subdivisions S`` uses a bumpy icosphere instead (S=7: 163,842 vertices).

Stages, in this process (``ru_maxrss`` is a running maximum, so each row is the
peak so far; ``tracemalloc`` is not used because it misses native allocations):

    write + read_mesh (binary PLY, OFF) -> get_operators(k, no cache) -> WKS (100 energies)
    -> NeuralField fit (FieldConfig() defaults: LBO k=15, 100 steps; anchors = 5% of a cap)

Then, with ``--match``, the real command in a child process::

    partialmatch match full.ply part.ply --features wks --json

(``--match-features network``: the default pipeline instead, the shipped network's
features, the orientation search, which a pair this size skips, and re-posing;
``--match-max-verts N``: the match's ``--max-verts``, default ``off``, the shapes as
given, as the runs before stop 35 matched them), where
``part.ply`` is the cap ``z >= z_cut`` of the full shape holding ``--part-fraction`` of
its vertices; the child's wall and CPU time, its own
per-stage (wall) seconds from its JSON and its peak RSS (``RUSAGE_CHILDREN``) are
recorded. Each in-process stage records wall and CPU (``process_time``) seconds:
on a shared machine the CPU seconds are the comparable number.

Usage (one thread, as in docs/robustness.md)::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \\
        python benchmarks/large_mesh.py --n-verts 200000 --json docs/results/robustness_large.json
    ... python benchmarks/large_mesh.py --n-verts 200000 --no-operators --match \\
        --json docs/results/robustness_large_match.json
    ... python benchmarks/large_mesh.py --n-verts 200000 --no-operators --no-field --match \\
        --match-features network --match-timeout 3000 --json docs/results/robustness_large_match_network.json
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _peak_mib(who=resource.RUSAGE_SELF) -> float:
    return resource.getrusage(who).ru_maxrss / 1024.0  # Linux: KiB


def fibonacci_sphere(n: int):
    """``n`` near-uniform points on the unit sphere and their convex-hull triangles
    (outward oriented): ``(vertices (n, 3), faces (2n - 4, 3))``."""
    from scipy.spatial import ConvexHull

    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    phi = np.pi * (1 + 5 ** 0.5) * i
    V = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    F = ConvexHull(V).simplices.astype(np.int64)
    nrm = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    flip = (nrm * V[F].mean(1)).sum(1) < 0
    F[flip] = F[flip][:, [0, 2, 1]]
    return V, F


def bumpy(vertices: np.ndarray, seed: int = 0) -> np.ndarray:
    """Radial bumps of +-5% (8 random plane waves): breaks the sphere's symmetries."""
    d = np.random.default_rng(seed).standard_normal((8, 3))
    return vertices * (1 + 0.05 * np.sin(vertices @ d.T * 3).sum(1, keepdims=True) / 8)


def make_mesh(n_verts: int | None, subdivisions: int | None):
    from partialmatch.mesh import Mesh
    from partialmatch.synthetic import icosphere

    if subdivisions is not None:
        m = icosphere(subdivisions)
        return Mesh(bumpy(m.vertices), m.faces, f"icosphere{subdivisions}")
    V, F = fibonacci_sphere(n_verts)
    return Mesh(bumpy(V), F, f"fibonacci{n_verts}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n-verts", type=int, default=200_000)
    p.add_argument("--subdivisions", type=int, default=None, help="a bumpy icosphere instead (7: 163,842 vertices)")
    p.add_argument("--k", type=int, default=128, help="eigenpairs of the operator stage (the network's k_eig "
                                                      "is 64 by default, WKS asks for 100)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--no-field", action="store_true", help="skip the in-process field fit")
    p.add_argument("--no-operators", action="store_true",
                   help="skip the in-process operator, WKS and field stages (e.g. to time only --match)")
    p.add_argument("--match", action="store_true", help="also run `partialmatch match --features wks` on it")
    p.add_argument("--match-features", choices=("wks", "network"), default="wks",
                   help="the match's features (network: the default pipeline, re-posing included)")
    p.add_argument("--match-max-verts", default="off", metavar="N|off",
                   help="the match's --max-verts (default off: the shapes as given, as until stop 35)")
    p.add_argument("--part-fraction", type=float, default=0.25, help="the part's share of the full vertices")
    p.add_argument("--match-timeout", type=float, default=900.0, help="seconds before the match is stopped")
    p.add_argument("--json", default=None, help="also write the numbers here")
    args = p.parse_args(argv)

    import torch

    torch.set_num_threads(args.threads)
    from partialmatch.descriptors import wks
    from partialmatch.fields import FieldConfig, NeuralField
    from partialmatch.geometry import get_operators
    from partialmatch.io import read_mesh, write_mesh
    from partialmatch.mesh import normalize_area, vertex_areas
    from partialmatch.synthetic import submesh

    rows = []

    def stage(name, fn):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        rows.append({"stage": name, "seconds": round(time.perf_counter() - t, 2),
                     "cpu_seconds": round(time.process_time() - c, 2), "peak_rss_mib": round(_peak_mib())})
        print(f"{name:<34} {rows[-1]['seconds']:>8.2f} s   peak RSS {rows[-1]['peak_rss_mib']:>6.0f} MiB", flush=True)
        return out

    base = _peak_mib()
    m = stage("build mesh", lambda: make_mesh(args.n_verts, args.subdivisions))
    print(f"mesh: {m.n_verts} vertices, {m.n_faces} faces; start RSS {base:.0f} MiB", flush=True)
    result = {"mesh": m.name, "n_verts": m.n_verts, "n_faces": m.n_faces, "k": args.k, "threads": args.threads,
              "start_rss_mib": round(base)}
    with tempfile.TemporaryDirectory() as tmp:
        ply, off = Path(tmp) / "full.ply", Path(tmp) / "full.off"
        stage("write_mesh (binary PLY + OFF)", lambda: (write_mesh(ply, m), write_mesh(off, m)))
        mesh = stage("read_mesh (binary PLY)", lambda: read_mesh(ply))
        stage("read_mesh (OFF)", lambda: read_mesh(off))
        mesh, _ = normalize_area(mesh)
        ops = None if args.no_operators else stage(f"get_operators(k={args.k})",
                                                   lambda: get_operators(mesh, k=args.k, cache=False))
        if ops is not None:
            stage("WKS (100 energies)", lambda: wks(ops.evals, ops.evecs, n_descr=100))
        if ops is not None and not args.no_field:
            rng = np.random.default_rng(0)
            z = mesh.vertices[:, 2]
            anchors = (z > 0.3 * z.max()) & (rng.random(mesh.n_verts) < 0.05)
            target = float(vertex_areas(mesh.vertices, mesh.faces)[z > 0.0].sum())
            field = stage("NeuralField fit (LBO k=15)", lambda: NeuralField(FieldConfig()).fit(ops, anchors, target))
            region = field.region_
            result["field_region_area"] = round(float(field.areas_[region].sum() / field.areas_.sum()), 4)
            result["field_target_area"] = round(target, 4)
            print(f"field region: {int(region.sum())} vertices, area fraction {result['field_region_area']:.3f} "
                  f"(target {target:.3f})")
        ops = None  # release the eigenvectors before the child process runs
        result["stages"] = rows
        result["in_process_seconds"] = round(sum(r["seconds"] for r in rows), 2)
        result["in_process_peak_rss_mib"] = round(_peak_mib())
        if args.match:
            z = m.vertices[:, 2]
            keep = z >= np.quantile(z, 1 - args.part_fraction)
            part = submesh(m, keep, name="part")
            pply = Path(tmp) / "part.ply"
            write_mesh(pply, part)
            cmd = [str(Path(sys.executable).with_name("partialmatch")), "match", str(ply), str(pply),
                   "--features", args.match_features, "--max-verts", args.match_max_verts, "--json"]
            env = dict(os.environ, PARTIALMATCH_CACHE="")  # no cache: every eigenpair is computed
            print(f"match: full {m.n_verts} vertices, part {part.n_verts} vertices: {' '.join(cmd[1:4])} ...",
                  flush=True)
            t = time.perf_counter()
            try:
                r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=args.match_timeout)
                wall = time.perf_counter() - t
                ch = resource.getrusage(resource.RUSAGE_CHILDREN)
                out = json.loads(r.stdout) if r.returncode == 0 else None
                result["match"] = {
                    "command": f"partialmatch match full.ply part.ply --features {args.match_features} "
                               f"--max-verts {args.match_max_verts} --json",
                    "n_full": m.n_verts, "n_part": part.n_verts, "returncode": r.returncode,
                    "wall_s": round(wall, 1), "cpu_s": round(ch.ru_utime + ch.ru_stime, 1),
                    "peak_rss_mib": round(_peak_mib(resource.RUSAGE_CHILDREN)),
                    "stage_seconds": {k: round(v, 2) for k, v in out["seconds"].items()} if out else None,
                    "region_vertices": out["region_vertices"] if out else None, "notes": out["notes"] if out else None,
                    "stderr_tail": r.stderr[-400:] if r.returncode else ""}
            except subprocess.TimeoutExpired:
                result["match"] = {"n_full": m.n_verts, "n_part": part.n_verts, "returncode": None,
                                   "timed_out_after_s": args.match_timeout}
            print("match:", json.dumps(result["match"]), flush=True)
    print(f"in-process total {result['in_process_seconds']:.1f} s, peak RSS {result['in_process_peak_rss_mib']} MiB")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        result["command"] = "python benchmarks/large_mesh.py " + " ".join(argv if argv is not None else sys.argv[1:])
        Path(args.json).write_text(json.dumps(result, indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
