"""Compare the seconds per pair of benchmark runs over the same pairs (an A/B timing).

    python benchmarks/timing_compare.py runs/timing/base.json runs/timing/new.json \
        [--method lbo] [--json docs/results/timing_compare.json]

For each run (a ``partialmatch bench`` JSON; the first is the reference) it prints the
mean and median seconds per pair, the same over the pairs the orientation search
searched (their rows' notes name the search) and over the others, the median ratio of
each pair's seconds to the reference's, and how many pairs have exactly the
reference's IoU. Pairs missing from a run are left out of its row. The runs should
have had the machine to themselves with the same thread counts; the ratios on code
both runs share tell how much the machine itself differed between them.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def torch_argmin_nearest(queries, points, chunk=None, chunk_bytes: int = 16 * 2 ** 20, dtype=None):
    """``partialmatch.fmaps.nearest_rows`` as until stop 28: each block's arg-min by
    torch rather than numpy (the same results; the benchmarks time the two)."""
    import torch

    dtype = dtype or torch.float32
    X = torch.as_tensor(np.asarray(points), dtype=dtype)
    Q = torch.as_tensor(np.asarray(queries), dtype=dtype)
    if chunk is None:
        chunk = max(32, min(4096, int(chunk_bytes // (2 * X.element_size() * max(len(X), 1)))))
    xx, Xt = (X * X).sum(dim=1), X.T.contiguous()
    out = np.empty(len(Q), dtype=np.int64)
    with torch.no_grad():
        for s in range(0, len(Q), chunk):
            q = Q[s:s + chunk]
            d = torch.addmm(xx[None, :].expand(len(q), -1), q, Xt, beta=1.0, alpha=-2.0)
            out[s:s + chunk] = d.argmin(dim=1).numpy()
    return out


def numpy_product_nearest(queries, points, chunk=None, chunk_bytes: int = 16 * 2 ** 20, dtype=None):
    """``partialmatch.fmaps.nearest_rows`` with each block's product in numpy (OpenBLAS)
    rather than torch (MKL), as stop 37 first had it and reverted (the per-call product
    was faster, the pipeline was not: docs/status.md, "New in stop 37"). Near-tied
    queries can get the other point (the two libraries round differently)."""
    import torch

    dt = np.float64 if dtype == torch.float64 else np.float32
    X, Q = np.asarray(points, dtype=dt), np.asarray(queries, dtype=dt)
    if chunk is None:
        chunk = max(32, min(4096, int(chunk_bytes // (2 * X.itemsize * max(len(X), 1)))))
    xx, Xt = (X * X).sum(axis=1), np.ascontiguousarray(-2.0 * X.T, dtype=dt)   # −2 is exact
    out = np.empty(len(Q), dtype=np.int64)
    for s in range(0, len(Q), chunk):
        d = Q[s:s + chunk] @ Xt
        d += xx
        out[s:s + chunk] = d.argmin(axis=1)
    return out


def timed(fn) -> tuple[float, object]:
    """The wall time of one call of ``fn`` and its result (the benchmarks' timer)."""
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def best_of(repeats: int, fn) -> tuple[float, object]:
    """The shortest wall time of ``repeats`` calls of ``fn`` and its last result."""
    times, out = [], None
    for _ in range(repeats):
        t, out = timed(fn)
        times.append(t)
    return min(times), out


def searched(row: dict, method: str) -> bool:
    """Whether the orientation search tried other orientations on this pair: its
    notes say what the search kept (a pair that passed the gate has no such note)."""
    notes = row["methods"][method].get("notes", [])
    return any(n.startswith("orientation search:") for n in notes)


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if len(x) else float("nan")


def _median(x: np.ndarray) -> float:
    return float(np.median(x)) if len(x) else float("nan")


def timing_stats(seconds, ref_seconds, is_searched, iou, ref_iou) -> dict:
    """The summary of one run's pairs against the reference's same pairs (arrays ``(n,)``
    each: seconds, the reference's seconds, whether the pair was searched, IoU, the
    reference's IoU): ``{pairs, mean, median, searched, mean_searched, mean_unsearched,
    ratio_median, ratio_median_searched, ratio_median_unsearched, same_iou}``."""
    sec, s = np.asarray(seconds, dtype=float), np.asarray(is_searched, dtype=bool)
    ratio = sec / np.asarray(ref_seconds, dtype=float)
    return {"pairs": len(sec), "mean": _mean(sec), "median": _median(sec), "searched": int(s.sum()),
            "mean_searched": _mean(sec[s]), "mean_unsearched": _mean(sec[~s]),
            "ratio_median": _median(ratio), "ratio_median_searched": _median(ratio[s]),
            "ratio_median_unsearched": _median(ratio[~s]),
            "same_iou": int(np.sum(np.asarray(iou) == np.asarray(ref_iou)))}


def compare(runs: list[dict], method: str = "lbo") -> list[dict]:
    """One :func:`timing_stats` per run against ``runs[0]``, on the pairs both hold (the
    search split is the reference's)."""
    ref = {r["name"]: r["methods"][method] | {"searched": searched(r, method)}
           for r in runs[0]["pairs"] if method in r["methods"]}
    out = []
    for run in runs:
        rows = [(r["methods"][method], ref[r["name"]]) for r in run["pairs"] if method in r["methods"]
                and r["name"] in ref]
        out.append(timing_stats([m["seconds"] for m, _ in rows], [f["seconds"] for _, f in rows],
                                [f["searched"] for _, f in rows], [m["iou"] for m, _ in rows],
                                [f["iou"] for _, f in rows]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="bench JSON files; the first is the reference")
    ap.add_argument("--method", default="lbo")
    ap.add_argument("--json", default=None, help="write the table here")
    args = ap.parse_args()
    summary = compare([json.loads(open(p).read()) for p in args.runs], args.method)
    cols = [("pairs", 5, 0), ("mean", 7, 2), ("median", 7, 2), ("searched", 8, 0), ("mean_searched", 13, 2),
            ("mean_unsearched", 15, 2), ("ratio_median", 12, 3), ("ratio_median_searched", 21, 3),
            ("ratio_median_unsearched", 23, 3), ("same_iou", 8, 0)]
    print("run".ljust(40) + " ".join(c.rjust(w) for c, w, _ in cols))
    for path, s in zip(args.runs, summary):
        print(path[-40:].ljust(40) + " ".join(f"{s[c]:{w}.{d}f}" if d else f"{s[c]:{w}d}" for c, w, d in cols))
    if args.json:
        from partialmatch.bench import write_result

        write_result(args.json, {"method": args.method, "runs": dict(zip(args.runs, summary))})


if __name__ == "__main__":
    main()
