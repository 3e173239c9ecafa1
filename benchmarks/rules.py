"""The shape of every choice rule written before its rows: a candidate replaces the
default only if it is at least ``margin`` above it on the mean over the sets (folds,
pair sets) and no more than ``set_loss`` below it on any one set; ties go to the
default."""

from __future__ import annotations


def verdict(per_set: dict[str, list[float]], default: str, margin: float = 0.005, set_loss: float = 0.01,
            cheapest_first: list[str] | None = None, tolerance: float = 0.0) -> str:
    """The label picked from ``{label: [mean IoU on each set]}`` (which must hold ``default``).
    With ``cheapest_first`` (labels ordered by cost) the pick, if it is not the default,
    gives way to the cheapest label that is within ``tolerance`` of its mean and itself
    passes the margin and the set loss."""
    mean = {k: sum(v) / len(v) for k, v in per_set.items()}

    def passes(k: str) -> bool:
        return (mean[k] >= mean[default] + margin
                and all(b >= d - set_loss for b, d in zip(per_set[k], per_set[default])))

    best = max(sorted(mean), key=mean.get)
    if not passes(best):
        return default
    for k in cheapest_first or []:
        if k != default and mean[k] >= mean[best] - tolerance and passes(k):
            return k
    return best


def costs_next_to_nothing(new_mean: float, old_mean: float, new_sets: list[float], old_sets: list[float],
                          tolerance: float, set_loss: float) -> bool:
    """The rule of a change for speed alone: its mean no more than ``tolerance`` below the
    old one's and no set's mean more than ``set_loss`` below the old one's."""
    return new_mean >= old_mean - tolerance and all(n >= o - set_loss for n, o in zip(new_sets, old_sets))


def set_name(d: dict) -> str:
    """How a tuning run's JSON (keys ``dataset``, ``checkpoint``, ``train_of_fold``,
    optionally ``variant``, ``pairs``) names its set of pairs."""
    return (f"{d['dataset']} {d['checkpoint']}" + (f", parts {d['variant']}" if d.get("variant") else "")
            + ("" if d.get("train_of_fold") is None else f" (training shapes of fold {d['train_of_fold']})")
            + (", the second set" if d.get("second_set") else "")
            + f", {len(d['pairs'])} pairs")


def read_sets(paths: list[str], default: str, log=print) -> dict[str, list[float]]:
    """``{label: [mean IoU on each set]}`` of tuning runs (JSON with ``mean_iou``:
    ``{label: mean IoU}``, one set each), each set's name passed to ``log``."""
    import json

    per_set: dict[str, list[float]] = {}
    for i, path in enumerate(paths):
        d = json.loads(open(path).read())
        log(f"set {i}: {set_name(d)}")
        for k, v in d["mean_iou"].items():
            per_set.setdefault(k, []).append(v)
    if default not in per_set or any(len(v) != len(paths) for v in per_set.values()):
        raise SystemExit("the runs must measure the same settings, the default among them")
    return per_set


def print_verdict(paths: list[str], default: str, margin: float = 0.005, set_loss: float = 0.01,
                  cheapest_first: list[str] | None = None, tolerance: float = 0.0, second_step=None) -> str:
    """Read tuning runs (:func:`read_sets`), print each label's mean IoU per set and over
    the sets, and the :func:`verdict`; return it. ``second_step(per_set) -> label``, a
    rule's step taken only when the verdict keeps the default, then decides (its
    docstring's first line is printed with its pick)."""
    per_set = read_sets(paths, default)
    print(f"{'setting':<8} " + " ".join(f"{'set ' + str(i):>7}" for i in range(len(paths))) + f" {'mean':>7}")
    for k, v in per_set.items():
        print(f"{k:<8} " + " ".join(f"{x:7.3f}" for x in v) + f" {sum(v) / len(v):7.3f}")
    pick = verdict(per_set, default, margin, set_loss, cheapest_first, tolerance)
    cheaper = "" if not cheapest_first else f"; the cheapest within {tolerance} of it that passes too"
    print(f"rule (the best by the mean, if {margin} above {default} and no set {set_loss} below{cheaper}): {pick}")
    if second_step is not None and pick == default:
        pick = second_step(per_set)
        print(f"{(second_step.__doc__ or 'second step').splitlines()[0].rstrip('.')}: {pick}")
    return pick


def report_rows(args, rows: list[dict], labels: list[str], **extra) -> None:
    """Print each label's mean IoU over a tuning run's ``rows`` (each ``{"iou": {label:
    IoU}}``) with the pairs it gains or loses more than 0.05 on against the first label,
    and write the run's JSON (``args.json``: dataset, checkpoint, train_of_fold, ``extra``,
    ``mean_iou``, pairs) for :func:`print_verdict`."""
    import numpy as np

    from partialmatch.bench import write_result

    iou = np.array([[r["iou"][k] for k in labels] for r in rows])
    head = {"dataset": args.dataset, "checkpoint": args.checkpoint, "train_of_fold": args.train_of_fold,
            **({"second_set": True} if getattr(args, "second_set", False) else {}), **extra}
    print(set_name({**head, "pairs": rows}))
    for j, k in enumerate(labels):
        d = iou[:, j] - iou[:, 0]
        print(f"{k:<8} IoU {iou[:, j].mean():.3f}  gained > 0.05: {int((d > 0.05).sum())}  "
              f"lost > 0.05: {int((d < -0.05).sum())}")
    if args.json:
        write_result(args.json, {**head, "mean_iou": dict(zip(labels, iou.mean(0).tolist())), "pairs": rows})


def verdict_requested(argv: list[str] | None, default: str, margin: float = 0.005, set_loss: float = 0.01,
                      cheapest_first: list[str] | None = None, tolerance: float = 0.0, second_step=None) -> bool:
    """A tuning script's ``--verdict FILE ...`` (``argv``: its arguments, ``None`` for
    the command line's): print the :func:`print_verdict` of those runs and say so."""
    import sys

    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--verdict":
        print_verdict(argv[1:], default, margin, set_loss, cheapest_first, tolerance, second_step)
        return True
    return False


def variants_main(argv: list[str] | None, doc: str, variants: dict, pair_row, default: str, margin: float,
                  set_loss: float, matcher_kw: dict | None = None, **verdict_kw) -> int:
    """The command of a tuning script that compares ``variants`` (label -> setting) on
    pairs each prepared once: ``--verdict FILE ...`` prints the verdict
    (:func:`print_verdict`; ``verdict_kw``: its ``cheapest_first``, ``tolerance`` and
    ``second_step``),
    else the pairs of :func:`partialmatch.bench.tuning_parser`'s arguments (and
    ``--variants``, a comma-separated subset) go through ``pair_row(matcher, pair,
    variants)`` with the default matcher of ``--checkpoint`` (``matcher_kw`` passed to
    it) and :func:`report_rows` prints and saves them."""
    if verdict_requested(argv, default, margin, set_loss, **verdict_kw):
        return 0
    from partialmatch.bench import tuning_parser, tuning_rows
    from partialmatch.matching import PartialMatcher

    ap = tuning_parser(doc)
    ap.add_argument("--variants", default=",".join(variants))
    args = ap.parse_args(argv)
    asked = {k: variants[k] for k in args.variants.split(",")}
    matcher = PartialMatcher.from_pretrained(args.checkpoint, **(matcher_kw or {}))
    rows = tuning_rows(args, matcher, lambda m, pair: pair_row(m, pair, asked))
    report_rows(args, rows, list(asked), variants=asked)
    return 0
