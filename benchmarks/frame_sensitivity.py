"""How much the network's frame costs (stop 40): both shapes of each pair turned the same
way, matched as they come and with the frame told (``--up-axis``, ``--front-axis``).

The input of the shipped models is the coordinates, and their training shapes (SHREC'16)
stand along z and face -y, turned only ±45° about z. A user's meshes may stand along
another axis (y: FAUST, SMPL, most exports) or face another way. On pairs that are no
model's test pairs (a fold model's CUTS training pairs), every variant turns both shapes
of a pair by one rotation about the full shape's centroid:

* ``given``: not turned;
* ``y-up``: turned to stand along y (the shortest rotation, z → y), still facing -y;
* ``yaw90``, ``yaw180``: turned a quarter / half turn about z (facing +x / +y);

each matched as it comes and, ``… told``, with the frame given to the network
(``y-up told``: ``up_axis="y"``; ``yaw90 told``: ``front_axis="x"``; ``yaw180 told``:
``front_axis="y"``), which should give back the ``given`` IoU up to rounding.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/frame_sensitivity.py --dataset shrec16-cuts --checkpoint cuts-foldF \\
        --train-of-fold F --json docs/results/frame_sensitivity_cutstrain_foldF.json   # F = 0, 2

Prints each variant's mean IoU (and the pairs it loses more than 0.05 on) and writes the
per-pair IoUs. No setting is chosen here.
"""

from __future__ import annotations

import numpy as np

from rules import report_rows

#: label -> (the turn of both shapes: (axis, angle in degrees) or "y-up", the frame told:
#: (up_axis, front_axis) or None)
VARIANTS = {"given": (None, None), "y-up": ("y-up", None), "y-up told": ("y-up", ("y", None)),
            "yaw90": (("z", 90), None), "yaw90 told": (("z", 90), ("z", "x")),
            "yaw180": (("z", 180), None), "yaw180 told": (("z", 180), ("z", "y"))}


def turn(kind) -> np.ndarray:
    """The rotation ``(3, 3)`` of a variant's turn."""
    from scipy.spatial.transform import Rotation

    from partialmatch.mesh import axis_vector, rotation_onto

    if kind is None:
        return np.eye(3)
    if kind == "y-up":
        return rotation_onto(axis_vector("z"), axis_vector("y"))
    axis, degrees = kind
    return Rotation.from_euler(axis, degrees, degrees=True).as_matrix()


class FrameRows:
    """One matcher per frame told, ``(up_axis, front_axis)`` or ``None`` (sharing the base
    matcher's distance worker; also ``tune_up_axis.py``'s); each variant matches the pair
    turned by its rotation."""

    def __init__(self):
        self.matchers: dict = {}

    def matcher(self, base, told):
        from partialmatch.matching import NetworkFeatures, PartialMatcher

        if told not in self.matchers:
            up, front = told or (None, None)
            features = NetworkFeatures(base.features.checkpoint, up_axis=up, front_axis=front)
            self.matchers[told] = PartialMatcher(features, distance_worker=base._distance_worker)
        return self.matchers[told]

    def __call__(self, base, pair) -> dict:
        from partialmatch.mesh import rotated
        from partialmatch.metrics import region_scores

        gt, areas = pair.gt_region(), pair.full_areas
        row = {"name": pair.name, "iou": {}}
        for label, (kind, told) in VARIANTS.items():
            R = turn(kind)
            res = self.matcher(base, told).match(rotated(pair.full, R), rotated(pair.part, R),
                                                 normalize=pair.norm is None)
            row["iou"][label] = region_scores(res.region, gt, areas)["iou"]
        return row


def main(argv=None) -> int:
    from partialmatch.bench import tuning_parser, tuning_rows
    from partialmatch.matching import PartialMatcher

    args = tuning_parser(__doc__).parse_args(argv)
    base = PartialMatcher.from_pretrained(args.checkpoint)
    rows = tuning_rows(args, base, FrameRows())
    report_rows(args, rows, list(VARIANTS), variants={k: str(v) for k, v in VARIANTS.items()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
