"""How long idle BLAS and OpenMP threads spin: the pipeline's time under each setting of
the thread libraries' wait variables, interleaved over separate processes.

    .venv/bin/python benchmarks/thread_waits.py --rounds 4 --json docs/results/thread_waits.json
    .venv/bin/python benchmarks/thread_waits.py --settings default,short --every 1 --operators computed \
        --json docs/results/thread_waits_all.json

After a parallel region OpenBLAS's threads (numpy's and scipy's similarity products)
keep spinning for ``2**OPENBLAS_THREAD_TIMEOUT`` cycles (default 2**28, a tenth of a
second on this machine) and GNU OpenMP's (torch's, and MKL's through it) for
``GOMP_SPINCOUNT`` loops (default 300,000 unless ``OMP_WAIT_POLICY`` is set) before they
sleep. On two cores a spinning thread takes the core that the next step (the distance
worker's Dijkstra, the other library's threads) wants. The variables are read once,
when each library loads, so every setting runs in its own processes. The SHREC'16 CUTS
pairs (every tenth by default, ``--every``) are cut into runs of consecutive pairs
(``--pairs-per-process``, 12); each round matches each run once under every setting, one
process each, in an order that rotates from run to run and round to round, so that the
machine's drift falls on every setting alike. A process matches its pairs with the fold
model that did not train on each (method ``lbo``), after one untimed warm-up match of
its first pair; ``--operators cached`` (the default) reads the operators from
``$PARTIALMATCH_CACHE``, ``computed`` gives each process an empty cache, so that it
computes every part's operators and each full shape's once, on its first pair of the
class (the warm-up has a cache of its own). The settings change when threads sleep, not
what they compute, so each pair's IoU must be the same under all of them (the table
says on how many pairs it is).

Settings (``--settings``, of these):

* ``default``: the variables unset, as the machine sets them;
* ``short``: ``OPENBLAS_THREAD_TIMEOUT=4`` (the least OpenBLAS takes) and
  ``GOMP_SPINCOUNT=30000``: :data:`partialmatch.threads.SHORT_WAITS`, which the
  ``partialmatch`` command sets since stop 39;
* ``passive``: ``OPENBLAS_THREAD_TIMEOUT=4`` and ``OMP_WAIT_POLICY=PASSIVE`` (OpenMP
  threads sleep at once);
* ``blas_short``: ``OPENBLAS_THREAD_TIMEOUT=4`` alone.

Every process runs with ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` and
``MKL_NUM_THREADS`` at ``--threads`` (2) and ``torch.set_num_threads(--threads)``; other
variables (``OPENBLAS_CORETYPE`` among them) are passed on as they are. Prints and saves
each setting's mean seconds per pair over all rounds (and per stage), its median ratio to
``default`` on the same (round, pair), and the ratio of each round's totals. Run it with
the machine to itself.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from partialmatch.threads import SHORT_WAITS

SETTINGS: dict[str, dict[str, str]] = {
    "default": {},
    "short": SHORT_WAITS,
    "passive": {"OPENBLAS_THREAD_TIMEOUT": "4", "OMP_WAIT_POLICY": "PASSIVE"},
    "blas_short": {"OPENBLAS_THREAD_TIMEOUT": "4"},
}
WAIT_VARIABLES = sorted({k for s in SETTINGS.values() for k in s})


def child(names: list[str], threads: int, data_dir: str | None, out: str, computed: bool) -> None:
    """Match ``names`` (after an untimed warm-up on the first, in a cache of its own when
    ``computed``) and write one row per pair (``name``, ``seconds``, ``stage_seconds``,
    ``iou``) to ``out`` as JSON."""
    import torch

    from partialmatch.bench import BenchConfig, checkpoint_for_pair, run_pair
    from partialmatch.datasets import load_pairs
    from partialmatch.geometry import WorkerSlot
    from partialmatch.matching import NetworkFeatures, PartialMatcher
    from partialmatch.training import default_split_path, read_split

    torch.set_num_threads(threads)
    config = BenchConfig(methods=("lbo",), geodesic_samples=0)
    split = read_split(default_split_path())
    slot = WorkerSlot(True)
    matchers: dict[str, PartialMatcher] = {}
    pairs = list(load_pairs("shrec16-cuts", data_dir, names=names))
    rows = []
    cache = os.environ.get("PARTIALMATCH_CACHE", "")
    warm = tempfile.mkdtemp(prefix="partialmatch-warm-") if computed else None
    for i, pair in enumerate([pairs[0]] + pairs):
        ckpt = checkpoint_for_pair("shrec16-cuts", pair.name, None, split)
        if ckpt not in matchers:
            matchers[ckpt] = PartialMatcher(NetworkFeatures(ckpt), distance_worker=slot)
        if warm is not None and i < 2:          # the warm-up's cache, then the timed one
            os.environ["PARTIALMATCH_CACHE"] = warm if i == 0 else cache
        res = run_pair(pair, {"net": matchers[ckpt], "wks": None}, config)["methods"]["lbo"]
        if i:
            rows.append({"name": pair.name, **{k: res[k] for k in ("seconds", "stage_seconds", "iou")}})
        elif computed:                          # nothing of the warm-up is kept
            shutil.rmtree(warm, ignore_errors=True)
            matchers.clear()
    Path(out).write_text(json.dumps(rows))


def summarise(runs: list[dict], settings: list[str]) -> dict:
    """Per setting: ``mean`` seconds per pair over every round, ``ratio_median`` (its
    seconds over ``default``'s on the same round and pair), ``round_ratios`` (each round's
    total over ``default``'s), ``same_iou`` (pairs whose IoU equals ``default``'s in every
    round), ``stages`` (mean seconds per stage)."""
    by: dict[tuple[int, str], dict[str, dict]] = {}
    for r in runs:
        by.setdefault((r["round"], r["setting"]), {}).update({row["name"]: row for row in r["rows"]})
    rounds = sorted({r["round"] for r in runs})
    out = {}
    for s in settings:
        names = sorted(by[rounds[0], s])
        ratios, totals, secs, stages, same = [], [], [], {}, set(names)
        for k in rounds:
            mine, ref = by[k, s], by[k, "default"]
            ratios += [mine[n]["seconds"] / ref[n]["seconds"] for n in names]
            totals.append(sum(mine[n]["seconds"] for n in names) / sum(ref[n]["seconds"] for n in names))
            secs += [mine[n]["seconds"] for n in names]
            same -= {n for n in names if mine[n]["iou"] != ref[n]["iou"]}
            for n in names:
                for st, x in mine[n]["stage_seconds"].items():
                    stages.setdefault(st, []).append(x)
        out[s] = {"variables": SETTINGS[s], "pairs": len(names), "rounds": len(rounds),
                  "mean": float(np.mean(secs)), "ratio_median": float(np.median(ratios)),
                  "round_ratios": [float(x) for x in totals], "same_iou": len(same),
                  "stages": {st: float(np.mean(x)) for st, x in sorted(stages.items())}}
    return out


def main() -> None:
    from partialmatch.bench import write_result
    from partialmatch.datasets import list_pairs

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--settings", default="default,short,passive", help=f"of {', '.join(SETTINGS)}")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--every", type=int, default=10, help="every N-th CUTS pair")
    ap.add_argument("--pairs-per-process", type=int, default=12)
    ap.add_argument("--operators", choices=("cached", "computed"), default="cached")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--data-dir", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)     # internal: names file, rows out
    args = ap.parse_args()
    if args.child:
        names_file, out = args.child.split(",")
        child(Path(names_file).read_text().split(), args.threads, args.data_dir, out, args.operators == "computed")
        return
    settings = [s.strip() for s in args.settings.split(",") if s.strip()]
    unknown = sorted(set(settings) - set(SETTINGS))
    if unknown:
        raise SystemExit(f"unknown setting(s) {', '.join(unknown)} (use {', '.join(SETTINGS)})")
    if "default" not in settings:
        settings.insert(0, "default")
    names = list_pairs("shrec16-cuts", args.data_dir)[::args.every]
    base = {k: v for k, v in os.environ.items() if k not in WAIT_VARIABLES}
    base.update({k: str(args.threads) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")})
    step = max(args.pairs_per_process, 1)
    chunks = [names[i:i + step] for i in range(0, len(names), step)]
    runs = []
    with tempfile.TemporaryDirectory(prefix="partialmatch-waits-") as tmp:
        for k in range(args.rounds):
            for c, chunk in enumerate(chunks):
                names_file = Path(tmp, f"names-{c}.txt")
                names_file.write_text("\n".join(chunk))
                turn = (k + c) % len(settings)
                for s in settings[turn:] + settings[:turn]:
                    out = Path(tmp, f"{k}-{c}-{s}.json")
                    cmd = [sys.executable, __file__, "--threads", str(args.threads), "--operators", args.operators,
                           "--child", f"{names_file},{out}"]
                    if args.data_dir:
                        cmd += ["--data-dir", args.data_dir]
                    env = {**base, **SETTINGS[s]}
                    if args.operators == "computed":
                        env["PARTIALMATCH_CACHE"] = tempfile.mkdtemp(prefix="partialmatch-computed-", dir=tmp)
                    subprocess.run(cmd, env=env, check=True)
                    if args.operators == "computed":
                        shutil.rmtree(env["PARTIALMATCH_CACHE"], ignore_errors=True)
                    rows = json.loads(out.read_text())
                    runs.append({"round": k, "run": c, "setting": s, "rows": rows})
                    print(f"round {k} run {c} {s:<10} {sum(r['seconds'] for r in rows):7.2f} s for {len(rows)} pairs",
                          flush=True)
    summary = summarise(runs, settings)
    for s, v in summary.items():
        print(f"{s:<10} {v['mean']:5.2f} s/pair  median ratio to default {v['ratio_median']:.3f}  rounds " +
              " ".join(f"{x:.3f}" for x in v["round_ratios"]) + f"  IoU as default on {v['same_iou']}/{v['pairs']}")
    if args.json:
        write_result(args.json, {"threads": args.threads, "operators": args.operators, "pairs": names,
                                 "pairs_per_process": step, "summary": summary, "runs": runs})


if __name__ == "__main__":
    main()
