"""Representation experiments with neural fields (docs/fields.md has the tables and the
exact commands that produced docs/results/fields_*.json).

    python benchmarks/fields_experiments.py variants --json docs/results/fields_variants.json
    python benchmarks/fields_experiments.py A --dataset shrec16-cuts --per-class 3 --json docs/results/fields_A_cuts.json
    python benchmarks/fields_experiments.py A --dataset shrec16-holes --per-class 2 --json docs/results/fields_A_holes.json
    python benchmarks/fields_experiments.py A --dataset pfarm --json docs/results/fields_A_pfarm.json
    python benchmarks/fields_experiments.py B --dataset shrec16-cuts --shapes 3 --json docs/results/fields_B_cuts.json
    python benchmarks/fields_experiments.py B --dataset pfarm --json docs/results/fields_B_pfarm.json
    python benchmarks/fields_experiments.py plot-B --json docs/results/fields_B_cuts.json \
        docs/results/fields_B_pfarm.json --out docs/img/fields_fig10.png

``variants`` — loss/threshold/optimiser variants (and RFF σ) fitted to 10% of the GT
region of the *training* pairs (shapes 1 and 2 of every SHREC'16 CUTS class, 16 pairs):
the measurement the defaults of :class:`partialmatch.fields.FieldConfig` were chosen by.
Each variant changes one thing of a base config (the defaults before the measurement,
150 steps); the current defaults are the row "base, 100 steps".

``A`` — paper Table 3: each embedding fitted to the complete GT region (every vertex
labelled, plain BCE, no area term, region f ≥ ½); LBO also with Dirichlet boundary and,
on HOLES, k = 30, 50. SHREC'16: shapes 1..``--per-class`` of each class (``--all``: all).

``B`` — paper Fig. 10: anchors = a random fraction r of the GT-region vertices, nothing
else known, target area = the partial shape's area; the default loss. On SHREC'16 every
embedding runs on the ``--shapes`` numbers of each class (default 3: 8 pairs outside the
training pairs) for every r, plus LBO on every pair at r = 10% (the acceptance number).

Every run is single-threaded (torch.set_num_threads(1)); set OMP_NUM_THREADS=1 too.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

FRACTIONS = (0.01, 0.02, 0.05, 0.10, 0.20, 0.50, 1.00)
TRAIN_SHAPES = {1, 2}   # the CUTS shape numbers (of every class) the defaults were chosen on
BASE = "base (defaults before this measurement: 150 steps)"     # label of the variants' base config


def _names(dataset: str, data_dir, shapes: set[int] | None) -> list[str]:
    from partialmatch.datasets import list_pairs

    names = list_pairs(dataset, data_dir)
    if shapes is None or dataset == "pfarm":
        return names
    return [n for n in names if int(n.rsplit("_", 1)[1]) in shapes]


_LOADED: dict = {}     # (dataset, name) -> Pair, so each pair is read (and its GT region built) once per run


def _pairs(dataset, data_dir, names) -> list:
    from partialmatch.datasets import load_pairs

    missing = [n for n in names if (dataset, n) not in _LOADED]
    if missing:
        for p in load_pairs(dataset, data_dir, names=missing):
            p.gt_region()
            _LOADED[(dataset, p.name)] = p
    return [_LOADED[(dataset, n)] for n in names]


def _run(dataset, data_dir, names, embeddings, fraction, seed=0, **kw) -> dict:
    from partialmatch.fields import represent_dataset

    return represent_dataset(_pairs(dataset, data_dir, names), embeddings, anchor_fraction=fraction,
                             seed=seed, total=len(names), **kw)


def _strip(res: dict) -> dict:
    return {e: {k: v for k, v in r.items()} for e, r in res.items()}


def _md_row(label: str, r: dict, n: int | None = None) -> str:
    s = f"| {label} | {r['precision']:.3f} | {r['recall']:.3f} | {r['iou']:.3f} | {r['seconds_per_fit']:.2f} |"
    return s + (f" {n} |" if n is not None else "")


def variant_configs() -> dict:
    """Label -> FieldConfig of the ``variants`` measurement."""
    from partialmatch.fields import FieldConfig

    # the base the variants vary: the defaults before this measurement (150 steps); the
    # current defaults are FieldConfig() = base with 100 steps (row "base, 100 steps")
    D = FieldConfig(steps=150, batch=2048, bf16=False)
    P = FieldConfig.paper()
    cfgs = {
        "paper preset (BCE all, printed h, λ=0.1, lr 1e-4, full batch, f ≥ 1/(2α))": P,
        "paper loss, lr 1e-3": P.with_(lr=1e-3, batch=D.batch),
        "paper loss, lr 1e-3, area threshold": P.with_(lr=1e-3, batch=D.batch, threshold="area"),
        "paper loss, corrected h, lr 1e-3": P.with_(lr=1e-3, batch=D.batch, h="corrected"),
        "paper loss, corrected h, λ=1 normalised, lr 1e-3": P.with_(lr=1e-3, batch=D.batch, h="corrected",
                                                                    area_norm="target", area_weight=1.0),
        "paper loss, corrected h, λ=0.1 normalised, area threshold, lr 3e-3": D.with_(loss="paper"),
        "labelled-only BCE, f ≥ ½": D.with_(loss="labelled", threshold="half"),
        "labelled-only BCE, area threshold": D.with_(loss="labelled", threshold="area"),
        BASE: D,
        "base, f ≥ ½ instead of area threshold": D.with_(threshold="half"),
        "base, no area term (λ=0)": D.with_(area_weight=0.0),
        "base, area term not normalised": D.with_(area_norm="none"),
        "base, λ=1": D.with_(area_weight=1.0),
        "base, λ=10": D.with_(area_weight=10.0),
        "base, printed h": D.with_(h="printed"),
        "base, printed h, f ≥ 1/(2α)": D.with_(h="printed", threshold="half"),
        "base, PU w=0.3": D.with_(pu_weight=0.3),
        "base, PU w=0.03": D.with_(pu_weight=0.03),
        "base, lr 1e-3": D.with_(lr=1e-3),
        "base, lr 1e-2": D.with_(lr=1e-2),
        "base, 300 steps": D.with_(steps=300),
        "base, 100 steps": D.with_(steps=100),
        "base, batch 1024": D.with_(batch=1024),
        "base, bf16": D.with_(bf16=True),
        "base, k=30": D.with_(k=30),
        "base, k=50": D.with_(k=50),
        "RFF σ=0.25": D.with_(embedding="rff", rff_sigma=0.25),
        "RFF σ=0.5": D.with_(embedding="rff", rff_sigma=0.5),
        "RFF σ=1": D.with_(embedding="rff", rff_sigma=1.0),
        "RFF σ=2": D.with_(embedding="rff", rff_sigma=2.0),
        "xyz": D.with_(embedding="xyz"),
    }
    return cfgs


def variants(args) -> dict:
    """Loss variants at 10% anchors on the training pairs."""
    from partialmatch.datasets import load_pairs
    from partialmatch.fields import FieldConfig, represent_pair, warm_up
    from partialmatch.geometry import get_operators
    from partialmatch.mesh import total_area
    from tqdm import tqdm

    cfgs = variant_configs()
    if args.only:
        cfgs = {k: v for k, v in cfgs.items() if any(o.lower() in k.lower() for o in args.only)}
    names = _names("shrec16-cuts", args.data_dir, set(range(1, args.per_class + 1)))
    if args.limit:
        names = names[: args.limit]
    rows: dict[str, list] = {k: [] for k in cfgs}
    warm_up()
    for i, pair in enumerate(tqdm(load_pairs("shrec16-cuts", args.data_dir, names=names), total=len(names),
                                  desc="pairs")):
        gt, ta = pair.gt_region(), total_area(pair.part)
        ops = get_operators(pair.full, k=50)
        for label, cfg in cfgs.items():
            rows[label].append({"name": pair.name, **represent_pair(pair.full, gt, ta, cfg, args.fraction,
                                                                    args.seed + i, ops)})
    out = {}
    for label, rs in rows.items():
        r = {m: float(np.mean([x[m] for x in rs])) for m in ("precision", "recall", "iou")}
        r["min_iou"] = float(np.min([x["iou"] for x in rs]))
        r["seconds_per_fit"] = float(np.mean([x["seconds"] for x in rs]))
        out[label] = {**r, "config": repr(cfgs[label]), "pairs": rs}
    doc = {"experiment": "variants", "fraction": args.fraction, "seed": args.seed, "pairs": names,
           "per_class": args.per_class,
           "base_config": repr(variant_configs()[BASE]), "default_config": repr(FieldConfig()), "variants": out}
    print(variants_table(doc))
    return doc


def variants_table(doc: dict) -> str:
    """The markdown table of a ``variants`` result: means, min IoU, and the paired IoU
    difference to the base config (mean ± standard error over pairs, pairs where the
    variant is better)."""
    v = doc["variants"]
    base = np.array([x["iou"] for x in v[BASE]["pairs"]]) if BASE in v else None
    lines = [f"SHREC'16 CUTS training pairs (shapes 1..{doc.get('per_class', 2)} of each class: "
             f"{len(doc['pairs'])}), {doc['fraction']:.0%} GT anchors, seed {doc['seed']}", "",
             "| variant | precision | recall | IoU | min IoU | ΔIoU vs base (± s.e.) | better on | s / fit |",
             "|---|---|---|---|---|---|---|---|"]
    for label, r in v.items():
        d = ""
        if base is not None:
            x = np.array([p["iou"] for p in r["pairs"]]) - base
            d = (f"{x.mean():+.4f} ± {x.std(ddof=1) / np.sqrt(len(x)):.4f} | {int((x > 0).sum())}/{len(x)}"
                 if label != BASE else "— | —")
        lines.append(f"| {label} | {r['precision']:.3f} | {r['recall']:.3f} | {r['iou']:.3f} | {r['min_iou']:.3f} "
                     f"| {d} | {r['seconds_per_fit']:.2f} |")
    return "\n".join(lines)


def a_table(doc: dict) -> str:
    """The markdown table of an ``A`` result."""
    lines = [f"Experiment A (complete GT labels), {doc['dataset']}", "",
             "| embedding | precision | recall | IoU | min IoU | s / fit | pairs |", "|---|---|---|---|---|---|---|"]
    for label, r in doc["results"].items():
        lo = min(p["iou"] for p in r["pairs"])
        lines.append(f"| {label} | {r['precision']:.3f} | {r['recall']:.3f} | {r['iou']:.3f} | {lo:.3f} "
                     f"| {r['seconds_per_fit']:.2f} | {len(r['pairs'])} |")
    return "\n".join(lines)


def b_table(doc: dict) -> str:
    """The markdown table of a ``B`` result (mean IoU per r and embedding; precision / recall in brackets)."""
    plan, res = doc["pairs"], doc["results"]
    lines = [f"Experiment B (random fraction r of GT vertices as anchors, target area known), {doc['dataset']}", "",
             "| r | " + " | ".join(f"{e.upper()} IoU (P / R), {len(plan[e])} pairs" for e in plan) + " |",
             "|---|" + "---|" * len(plan)]
    for r in doc["fractions"]:
        cells = [res[e][f"{r:g}"] for e in plan]
        lines.append(f"| {r:.0%} | " + " | ".join(f"{c['iou']:.3f} ({c['precision']:.2f} / {c['recall']:.2f})"
                                                  for c in cells) + " |")
    a = doc.get("lbo_all_pairs_r10")
    if a:
        lines += ["", f"LBO, r = 10%, all {len(a['pairs'])} pairs: precision {a['precision']:.3f}, recall "
                      f"{a['recall']:.3f}, IoU {a['iou']:.3f} (min {a['min_iou']:.3f}, {a['pairs_below_0.85']} pairs "
                      f"below 0.85); the {a['held_out']['pairs']} pairs outside the training shapes: IoU "
                      f"{a['held_out']['iou']:.3f}"]
    return "\n".join(lines)


def experiment_a(args) -> dict:
    # SHREC'16: shapes 1..per_class of every class to keep the run short; PFARM: all
    names = _names(args.dataset, args.data_dir, None if args.all else set(range(1, args.per_class + 1)))
    if args.limit:
        names = names[: args.limit]
    runs = {
        "LBO k=15": dict(embeddings=["lbo"], k=15),
        "RFF": dict(embeddings=["rff"]),
        "xyz": dict(embeddings=["xyz"]),
        "LBO k=15 Dirichlet": dict(embeddings=["lbo"], k=15, boundary="dirichlet"),
    }
    if args.dataset == "shrec16-holes":
        runs["LBO k=30"] = dict(embeddings=["lbo"], k=30)
        runs["LBO k=50"] = dict(embeddings=["lbo"], k=50)
    out = {}
    print(f"\nExperiment A (complete GT labels), {args.dataset}, {len(names)} pairs\n")
    for label, kw in runs.items():
        res = _run(args.dataset, args.data_dir, names, fraction=None, seed=args.seed, **kw)
        out[label] = next(iter(res.values()))
    print("| embedding | precision | recall | IoU | s / fit | pairs |\n|---|---|---|---|---|---|")
    for label, r in out.items():
        print(_md_row(label, r, len(r["pairs"])))
    return {"experiment": "A", "dataset": args.dataset, "seed": args.seed, "results": out}


def experiment_b(args) -> dict:
    dataset = args.dataset
    all_names = _names(dataset, args.data_dir, None)
    sub = _names(dataset, args.data_dir, set(args.shapes))
    if args.limit:
        all_names, sub = all_names[: args.limit], sub[: args.limit]
    # SHREC'16: every embedding on the given shape numbers of every class (default 3: 8
    # pairs, none of the training pairs the defaults were chosen on) for each r, and LBO
    # on all pairs at r = 10% (the acceptance number)
    plan = {"lbo": sub, "rff": sub, "xyz": sub}
    out: dict = {e: {} for e in plan}
    for e, names in plan.items():
        for r in FRACTIONS:
            res = _run(dataset, args.data_dir, names, [e], fraction=r, seed=args.seed)
            out[e][f"{r:g}"] = res[e]
    all10 = None
    if dataset != "pfarm" and not args.no_all:
        all10 = _run(dataset, args.data_dir, all_names, ["lbo"], fraction=0.10, seed=args.seed)["lbo"]
        held = [r for r in all10["pairs"] if int(r["name"].rsplit("_", 1)[1]) not in TRAIN_SHAPES]
        ious = np.array([r["iou"] for r in all10["pairs"]])
        all10["held_out"] = {m: float(np.mean([r[m] for r in held])) for m in ("precision", "recall", "iou")}
        all10["held_out"]["pairs"] = len(held)
        all10["min_iou"] = float(ious.min())
        all10["pairs_below_0.85"] = int((ious < 0.85).sum())
        print(f"\nLBO, r = 10%, all {len(all_names)} pairs: precision {all10['precision']:.3f} "
              f"recall {all10['recall']:.3f} IoU {all10['iou']:.3f} (min {ious.min():.3f}, "
              f"{int((ious < 0.85).sum())} pairs below 0.85); the {len(held)} pairs outside the training "
              f"shapes {sorted(TRAIN_SHAPES)}: IoU {all10['held_out']['iou']:.3f}")
    print(f"\nExperiment B (random fraction r of GT vertices as anchors, target area known), {dataset}\n")
    print("| r | " + " | ".join(f"{e} IoU ({len(plan[e])} pairs)" for e in plan) + " |")
    print("|---|" + "---|" * len(plan))
    for r in FRACTIONS:
        print(f"| {r:.0%} | " + " | ".join(f"{out[e][f'{r:g}']['iou']:.3f}" for e in plan) + " |")
    return {"experiment": "B", "dataset": dataset, "seed": args.seed, "fractions": list(FRACTIONS), "shapes": args.shapes,
            "pairs": {e: n for e, n in plan.items()}, "results": out, "lbo_all_pairs_r10": all10}


def plot_b(args) -> None:
    from partialmatch.viz import _pyplot

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.0, 3.6), dpi=120)
    styles = {"shrec16-cuts": "-", "pfarm": "--"}
    lowest = 1.0
    for path in args.json:
        doc = json.loads(Path(path).read_text())
        for e, per_r in doc["results"].items():
            rs = sorted(per_r, key=float)
            x = [100 * float(r) for r in rs]
            y = [per_r[r]["iou"] for r in rs]
            n = len(doc["pairs"][e])
            lowest = min(lowest, min(y))
            ax.plot(x, y, styles.get(doc["dataset"], "-"), marker="o", ms=3,
                    label=f"{doc['dataset']} {e.upper()} ({n})")
    ax.set_xscale("log")
    ax.set_xticks([1, 2, 5, 10, 20, 50, 100])
    ax.set_xticklabels(["1", "2", "5", "10", "20", "50", "100"])
    ax.set_xlabel("anchors: % of GT-region vertices (recall on GT)")
    ax.set_ylabel("mean IoU")
    ax.set_ylim(min(0.5, np.floor(20 * lowest) / 20), 1.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("Neural fields from sparse GT anchors (cf. paper Fig. 10)", fontsize=9)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)
    print(args.out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    for name in ("variants", "A", "B"):
        s = sub.add_parser(name)
        s.add_argument("--data-dir", default=None)
        s.add_argument("--seed", type=int, default=0)
        s.add_argument("--json", default=None)
        s.add_argument("--limit", type=int, default=None, help="first N pairs only (development)")
        if name == "A":
            s.add_argument("--all", action="store_true", help="every pair, not shapes 1..per-class of each class")
            s.add_argument("--per-class", type=int, default=3, help="SHREC'16: shapes 1..N of each class (default 3)")
        if name == "B":
            s.add_argument("--shapes", type=int, nargs="+", default=[3],
                           help="SHREC'16: these shape numbers of each class for the r sweep (default 3)")
            s.add_argument("--no-all", action="store_true", help="skip LBO at r = 10%% on every pair")
        if name == "variants":
            s.add_argument("--fraction", type=float, default=0.10)
            s.add_argument("--per-class", type=int, default=2,
                           help="training pairs: shapes 1..N of each CUTS class (default 2: 16 pairs)")
            s.add_argument("--only", nargs="+", default=None, help="only variants whose label contains one of these")
        else:
            s.add_argument("--dataset", default="shrec16-cuts", choices=["shrec16-cuts", "shrec16-holes", "pfarm"])
    s = sub.add_parser("table", help="print the markdown table of saved result JSON files")
    s.add_argument("json", nargs="+")
    s = sub.add_parser("plot-B")
    s.add_argument("--json", nargs="+", required=True)
    s.add_argument("--out", required=True)
    args = ap.parse_args(argv)

    import torch

    torch.set_num_threads(1)
    if args.what == "table":
        for path in args.json:
            doc = json.loads(Path(path).read_text())
            print({"variants": variants_table, "A": a_table, "B": b_table}[doc["experiment"]](doc) + "\n")
        return 0
    if args.what == "plot-B":
        plot_b(args)
        return 0
    doc = {"variants": variants, "A": experiment_a, "B": experiment_b}[args.what](args)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
