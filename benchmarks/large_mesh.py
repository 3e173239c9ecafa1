"""Time and peak memory of the pipeline's per-shape stages on one large mesh.

A bumpy icosphere (``--subdivisions 7``: 163,842 vertices, 327,680 faces; the
bumps break the sphere's eigenvalue multiplicities, as a scan would) is written
as a binary PLY and an OFF file, then:

    read_mesh (PLY and OFF) -> get_operators(k=128, no cache) -> WKS (100 energies)
    -> NeuralField fit (paper settings of FieldConfig(), LBO k=15, 5% anchors on a cap)

Peak memory is the process's peak resident set (``ru_maxrss``) after each stage:
a running maximum, so a stage that needs less than an earlier one adds nothing.

Usage (one thread, as in docs/robustness.md)::

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 python benchmarks/large_mesh.py --subdivisions 7
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subdivisions", type=int, default=7)
    p.add_argument("--k", type=int, default=128)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", default=None, help="also write the numbers here")
    args = p.parse_args(argv)

    import torch

    torch.set_num_threads(args.threads)
    from partialmatch.descriptors import wks
    from partialmatch.fields import FieldConfig, NeuralField
    from partialmatch.geometry import get_operators
    from partialmatch.io import read_mesh, write_mesh
    from partialmatch.mesh import normalize_area
    from partialmatch.synthetic import icosphere

    rows = []

    def stage(name, fn):
        t = time.perf_counter()
        out = fn()
        rows.append({"stage": name, "seconds": round(time.perf_counter() - t, 2), "peak_rss_mib": round(_peak_mib())})
        print(f"{name:<28} {rows[-1]['seconds']:>8.2f} s   peak RSS {rows[-1]['peak_rss_mib']:>6.0f} MiB", flush=True)
        return out

    base = _peak_mib()
    m = icosphere(args.subdivisions)
    rng = np.random.default_rng(0)
    d = rng.standard_normal((8, 3))
    bump = 1 + 0.05 * np.sin(m.vertices @ d.T * 3).sum(1, keepdims=True) / 8
    m = m.with_vertices(m.vertices * bump)
    print(f"mesh: {m.n_verts} vertices, {m.n_faces} faces; start RSS {base:.0f} MiB", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        ply, off = Path(tmp) / "large.ply", Path(tmp) / "large.off"
        write_mesh(ply, m)
        write_mesh(off, m)
        mesh = stage("read_mesh (binary PLY)", lambda: read_mesh(ply))
        stage("read_mesh (OFF)", lambda: read_mesh(off))
    mesh, _ = normalize_area(mesh)
    ops = stage(f"get_operators(k={args.k})", lambda: get_operators(mesh, k=args.k, cache=False))
    stage("WKS (100 energies)", lambda: wks(ops.evals, ops.evecs, n_descr=100))
    anchors = (mesh.vertices[:, 2] > 0.3 * mesh.vertices[:, 2].max()) & (rng.random(mesh.n_verts) < 0.05)
    cap = mesh.vertices[:, 2] > 0.0
    from partialmatch.mesh import vertex_areas

    target = float(vertex_areas(mesh.vertices, mesh.faces)[cap].sum())
    field = stage("NeuralField fit (LBO k=15)", lambda: NeuralField(FieldConfig()).fit(ops, anchors, target))
    region = field.region_
    print(f"field region: {int(region.sum())} vertices, area fraction "
          f"{float(field.areas_[region].sum() / field.areas_.sum()):.3f} (target {target:.3f})")
    result = {"n_verts": m.n_verts, "n_faces": m.n_faces, "k": args.k, "threads": args.threads, "stages": rows,
              "total_seconds": round(sum(r["seconds"] for r in rows), 2), "peak_rss_mib": round(_peak_mib())}
    print(f"total {result['total_seconds']:.1f} s, peak RSS {result['peak_rss_mib']} MiB")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
