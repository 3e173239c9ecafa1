"""Evaluation measures.

Region scores (paper sec. 5, Table 1 and Fig. 6): precision, recall and IoU of a
predicted region on the full shape against the ground-truth region, area-weighted
by the full shape's vertex areas (or by vertex counts).

Edge cases (documented convention): if the prediction and the ground truth are both
empty (zero weight), all three scores are 1; if exactly one of them is empty, all
three are 0 (an empty prediction is not rewarded with precision 1, and a
non-empty prediction against an empty ground truth gets no recall).
"""

from __future__ import annotations

import numpy as np


def region_scores(pred: np.ndarray, gt: np.ndarray, areas: np.ndarray | None = None) -> dict[str, float]:
    """Area-weighted precision, recall and IoU of boolean regions ``(n,)``.

    ``precision = A(pred ∩ gt) / A(pred)``, ``recall = A(pred ∩ gt) / A(gt)``,
    ``iou = A(pred ∩ gt) / A(pred ∪ gt)`` with ``A`` the sum of ``areas`` ``(n,)``
    (``None``: every vertex weighs 1). See the module docstring for empty regions.
    """
    pred = np.asarray(pred, dtype=bool).reshape(-1)
    gt = np.asarray(gt, dtype=bool).reshape(-1)
    if pred.shape != gt.shape:
        raise ValueError(f"prediction has {pred.size} entries, ground truth {gt.size}")
    w = np.ones(pred.size) if areas is None else np.asarray(areas, dtype=np.float64).reshape(-1)
    if w.shape != pred.shape:
        raise ValueError(f"areas has {w.size} entries, regions {pred.size}")
    if np.any(w < 0):
        raise ValueError("areas must be non-negative")
    a_p, a_g = float(w[pred].sum()), float(w[gt].sum())
    a_i = float(w[pred & gt].sum())
    a_u = a_p + a_g - a_i
    if a_p <= 0 and a_g <= 0:
        return {"precision": 1.0, "recall": 1.0, "iou": 1.0}
    if a_p <= 0 or a_g <= 0:
        return {"precision": 0.0, "recall": 0.0, "iou": 0.0}
    return {"precision": min(a_i / a_p, 1.0), "recall": min(a_i / a_g, 1.0), "iou": min(a_i / a_u, 1.0)}


def vertex_region_scores(pred: np.ndarray, gt: np.ndarray) -> dict[str, float]:
    """:func:`region_scores` with every vertex weighing 1."""
    return region_scores(pred, gt, None)


def cumulative_curve(values: np.ndarray, thresholds: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Cumulative curve (paper Fig. 6): for each threshold ``t`` the fraction of
    ``values`` ``(n,)`` that are ``>= t``. Default thresholds ``linspace(0, 1, 101)``.

    Returns ``(thresholds (T,), fraction (T,))``; an empty ``values`` gives zeros.
    """
    t = np.linspace(0.0, 1.0, 101) if thresholds is None else np.asarray(thresholds, dtype=np.float64)
    v = np.sort(np.asarray(values, dtype=np.float64).reshape(-1))
    if v.size == 0:
        return t, np.zeros_like(t)
    frac = 1.0 - np.searchsorted(v, t, side="left") / v.size
    return t, frac
