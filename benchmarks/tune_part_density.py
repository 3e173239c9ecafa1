"""Whether to decimate parts denser than the full shape (``PartialMatcher(part_density=...)``),
chosen on pairs that are no model's test pairs: a rule written before its rows (stop 27).

PFARM's scans are 1.0–3.1× as dense as the SMPL shape they are matched to (docs/status.md,
PFARM); with a denser part, fewer of its vertices can be in mutual pairs and every stage
after the operators costs more. ``part_density=X`` decimates a part whose vertex density
is above X × the full shape's to X × (:meth:`PartialMatcher.coarsened`). Each pair is run
with the part as given and with it subdivided once (1-to-4, about 4× the vertices, the
same surface: ``benchmarks/discretisation.py``), under each setting, the default pipeline
otherwise:

    for V in original subdivide; do
        OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_part_density.py --dataset shrec16-cuts \\
            --checkpoint cuts-fold0 --train-of-fold 0 --limit 20 --variant $V \\
            --json docs/results/tune_part_density_cutstrain_fold0_$V.json
        OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_part_density.py --dataset faust-cuts \\
            --checkpoint cuts-fold0 --limit 20 --variant $V --json docs/results/tune_part_density_faust_fold0_$V.json
    done
    .venv/bin/python benchmarks/tune_part_density.py --verdict docs/results/tune_part_density_*.json

**The rule**, committed before any of the four runs: of ``off`` (the default), ``1.5``
and ``1``, the setting with the highest mean over the four sets of each set's mean IoU
becomes the default if that mean is at least 0.005 above ``off``'s and it loses no more
than 0.01 on any set; otherwise the default stays off (ties go to it). PFARM and the
held-out CUTS pairs are run once after the choice, only if the default changes.
"""

from __future__ import annotations

from rules import report_rows, verdict_requested

SETTINGS = {"off": None, "1.5": 1.5, "1": 1.0}
DEFAULT = "off"
MARGIN, SET_LOSS = 0.005, 0.01


def pair_row(matchers: dict, pair, variant: str) -> dict:
    """``{"name", "n_part", "iou": {setting: IoU}, "n_matched": {setting: vertices matched}}``
    of one pair, its part as ``variant`` makes it."""
    from discretisation import variant_pair

    from partialmatch.metrics import region_scores

    vp, _ = variant_pair(pair, variant)
    gt, areas = vp.gt_region(), vp.full_areas
    row = {"name": pair.name, "n_part": vp.part.n_verts, "iou": {}, "n_matched": {}}
    for label, m in matchers.items():
        prep = m.prepare(vp.full, vp.part, normalize=vp.norm is None)
        res = m.match_prepared(prep)
        row["iou"][label] = region_scores(res.region, gt, areas)["iou"]
        row["n_matched"][label] = prep.part.n_verts
    return row


def main(argv=None) -> int:
    if verdict_requested(argv, DEFAULT, MARGIN, SET_LOSS):
        return 0
    from partialmatch.bench import tuning_parser, tuning_rows
    from partialmatch.matching import NetworkFeatures, PartialMatcher

    ap = tuning_parser(__doc__)
    ap.add_argument("--variant", default="original", choices=["original", "subdivide"])
    ap.add_argument("--settings", default=",".join(SETTINGS))
    args = ap.parse_args(argv)
    features = NetworkFeatures(args.checkpoint)
    # max_verts=None: the parts as the rule measured them (subdivided ones reach 35,000
    # vertices, which the matcher's default since stop 35 would decimate)
    matchers = {k: PartialMatcher(features, part_density=SETTINGS[k], max_verts=None) for k in args.settings.split(",")}
    rows = tuning_rows(args, None, lambda _, pair: pair_row(matchers, pair, args.variant))
    report_rows(args, rows, list(matchers), variant=args.variant, settings=list(matchers))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
