"""Matrix products of the anchor stage through torch's BLAS and through numpy's.

    OMP_NUM_THREADS=2 OPENBLAS_NUM_THREADS=2 MKL_NUM_THREADS=2 .venv/bin/python benchmarks/blas_speed.py \
        --json docs/results/blas_speed.json

The similarity pass (:func:`partialmatch.anchors.similarity_stats`) and the nearest
signatures (:func:`partialmatch.fmaps.nearest_rows`) spend most of their time in one
product each. torch's CPU wheels run them through MKL; numpy's wheels through OpenBLAS.
On this project's AMD processor the two differ, and taking turns between them costs
(our reading: one library's threads still spin while the other's run). Sizes are
those of a CUTS pair (10,000 full vertices, a chunk of 2,237 partial ones, 128 features;
5,202 × 10,000 signatures of 32 graph distances, in blocks of 8 MiB). Random data, a
fixed seed; each case is timed ``--repeat`` times in turn with the others (as in the
pipeline, where each step follows another library's), then ``--repeat`` times alone (the
library's own speed), and the minimum and median of both are printed.

Cases:
* ``product torch`` / ``product numpy``: ``S = F_f F_pᵀ`` for one chunk, float32;
* ``pass torch``: that product and the two arg-max reductions of a similarity chunk
  in torch (what ``similarity_stats`` did on the CPU until stop 25, and does on another
  device); ``pass numpy+torch``: the product in numpy, the reductions in torch;
  ``pass numpy``: all in numpy (``similarity_stats`` on the CPU since stop 26);
* ``signatures torch`` / ``signatures numpy``: one block of ``nearest_rows`` in float64,
  ``|x|² − 2 q·x`` and the row arg-min;
* ``linear torch`` / ``linear numpy``: one of the feature network's linear layers on a
  full shape, ``(10,000, 128) @ (128, 128)``, float32 (the network runs in torch).

Not a test: it measures, and says nothing about the results, which differ between the
two libraries in the last digits (so a switch would change benchmark results).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from timing_compare import timed

from partialmatch.anchors import _max_over_rows_torch, max_over_rows


def cases(seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    Ff = torch.nn.functional.normalize(torch.randn(10000, 128, generator=g), dim=1)
    Fp = torch.nn.functional.normalize(torch.randn(2237, 128, generator=g), dim=1)
    a, b = Ff.numpy(), Fp.numpy()
    X = torch.rand(10000, 32, generator=g, dtype=torch.float64)
    Q = torch.rand(104, 32, generator=g, dtype=torch.float64)     # 104 × 10,000 × 8 bytes ≈ 8 MiB
    xx, Xt = (X * X).sum(dim=1), X.T.contiguous()
    xn, Xtn, qn = xx.numpy(), Xt.numpy(), Q.numpy()
    block = np.empty((len(qn), len(xn)))
    H = torch.randn(10000, 128, generator=g)
    W = torch.randn(128, 128, generator=g)
    Hn, Wn = H.numpy(), W.numpy()

    def pass_torch():                                     # anchors._similarity_stats_torch's steps
        S = Ff @ Fp.T
        _max_over_rows_torch(S)
        S.max(dim=1)

    def pass_mixed():
        S = torch.from_numpy(a @ b.T)
        _max_over_rows_torch(S)
        S.max(dim=1)

    def pass_numpy():                                     # anchors.similarity_stats' steps on the CPU
        S = a @ b.T
        max_over_rows(S)
        S[np.arange(len(S)), S.argmax(axis=1)]

    def sig_torch():
        torch.addmm(xx[None, :].expand(len(Q), -1), Q, Xt, beta=1.0, alpha=-2.0).argmin(dim=1)

    def sig_numpy():
        np.matmul(qn, Xtn, out=block)
        np.multiply(block, -2.0, out=block)
        np.add(block, xn, out=block)
        block.argmin(axis=1)

    return {"product torch": lambda: Ff @ Fp.T, "product numpy": lambda: a @ b.T,
            "pass torch": pass_torch, "pass numpy+torch": pass_mixed, "pass numpy": pass_numpy,
            "signatures torch": sig_torch, "signatures numpy": sig_numpy,
            "linear torch": lambda: H @ W, "linear numpy": lambda: Hn @ Wn}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--threads", type=int, default=2, help="torch.set_num_threads")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    cs = cases()
    for f in cs.values():                                 # warm up
        f()
    turns: dict[str, list[float]] = {k: [] for k in cs}
    for _ in range(a.repeat):                             # in turn, so a drift falls on every case alike
        for k, f in cs.items():
            turns[k].append(timed(f)[0])
    alone = {}
    for k, f in cs.items():                               # each alone: no other library's threads between runs
        f()
        alone[k] = [timed(f)[0] for _ in range(a.repeat)]
    print(f"{'case':<20} {'in turn: min ms':>16} {'median ms':>10} {'alone: min ms':>14} {'median ms':>10}")
    rows = {}
    for k in cs:
        rows[k] = {"min_s": float(np.min(turns[k])), "median_s": float(np.median(turns[k])), "all_s": turns[k],
                   "alone_min_s": float(np.min(alone[k])), "alone_median_s": float(np.median(alone[k])),
                   "alone_all_s": alone[k]}
        print(f"{k:<20} {1e3 * rows[k]['min_s']:16.1f} {1e3 * rows[k]['median_s']:10.1f} "
              f"{1e3 * rows[k]['alone_min_s']:14.1f} {1e3 * rows[k]['alone_median_s']:10.1f}")
    print(f"torch {torch.__version__} ({'MKL' if torch.backends.mkl.is_available() else 'no MKL'}), "
          f"numpy {np.__version__}, {a.threads} torch threads")
    if a.json:
        from partialmatch.io import atomic_path

        with atomic_path(Path(a.json)) as tmp:
            Path(tmp).write_text(json.dumps({"repeat": a.repeat, "threads": a.threads, "torch": torch.__version__,
                                             "numpy": np.__version__, "cases": rows}, indent=1))
        print(f"wrote {a.json}")


if __name__ == "__main__":
    main()
