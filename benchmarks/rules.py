"""The shape of every choice rule written before its rows: a candidate replaces the
default only if it is at least ``margin`` above it on the mean over the sets (folds,
pair sets) and no more than ``set_loss`` below it on any one set; ties go to the
default."""

from __future__ import annotations


def verdict(per_set: dict[str, list[float]], default: str, margin: float = 0.005, set_loss: float = 0.01) -> str:
    """The label picked from ``{label: [mean IoU on each set]}`` (which must hold ``default``)."""
    mean = {k: sum(v) / len(v) for k, v in per_set.items()}
    best = max(sorted(mean), key=mean.get)
    ok = (mean[best] >= mean[default] + margin
          and all(b >= d - set_loss for b, d in zip(per_set[best], per_set[default])))
    return best if ok else default
