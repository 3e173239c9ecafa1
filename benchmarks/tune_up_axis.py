"""The network's input frame for humans (stop 40), on pairs that are no model's test
pairs: a rule written before its rows.

The shipped models were trained on SHREC'16 shapes, which stand along z, and their
input is the coordinates. FAUST and PFARM (SMPL) stand along y, and until stop 40 the
benchmarks gave them to the network as stored, on their backs as far as the network
could tell. :class:`partialmatch.matching.NetworkFeatures` can now turn its input
(``up_axis``): the network sees both shapes of a pair turned by the shortest rotation
that takes the named axis onto z (for y: a quarter turn about x; the shapes then face
-y), everything else stays as given.

A probe before this rule (``runs/``, not committed) turned the shapes so that y is up
on 20 of the first 40 FAUST validation pairs with `cuts-fold0` and on the five PFARM
pairs with `cuts`, and saw both gain. So the first set
below is not independent of the choice to try it, and PFARM, seen in the probe, is no
clean held-out set for it; the case for the change is the a-priori one (the models'
training frame), which this rule checks on pairs no model has seen.

Variants (each pair prepared and matched once per variant, the default pipeline
otherwise):

* ``given``: the coordinates as stored (the bench until stop 40);
* ``up``: turned so that y is up (``up_axis="y"``);
* ``up-turned``: the same, then a half turn about z (facing +y instead of -y: the front
  axis -z, ``front_axis="-z"``): whether the facing matters as much as the up axis (the
  training's yaw augmentation is ±45°).

Sets: the 40 FAUST validation pairs with `cuts-fold0` and with `cuts-fold2`, and the
next 40 FAUST pairs (``--second-set``) with `cuts-fold1`:

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_up_axis.py --dataset faust-cuts --checkpoint cuts-fold0 \\
        --json docs/results/tune_up_axis_faust_fold0.json
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_up_axis.py --dataset faust-cuts --checkpoint cuts-fold2 \\
        --json docs/results/tune_up_axis_faust_fold2.json
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/tune_up_axis.py --dataset faust-cuts --checkpoint cuts-fold1 \\
        --second-set --json docs/results/tune_up_axis_faust_fold1_second.json
    .venv/bin/python benchmarks/tune_up_axis.py --verdict docs/results/tune_up_axis_*.json

**The rule**, committed before any of the three runs: the variant with the highest mean
over the three sets of each set's mean IoU replaces ``given`` if that mean is at least
0.005 above ``given``'s and it loses no more than 0.01 on any set; otherwise ``given``
stays (ties go to it). If ``up`` wins, `bench pfarm` and `bench faust-cuts` turn their
shapes so that y is up by default (the data sets' ``UP_AXIS``), and PFARM is then run
once with the `cuts` model; if ``up-turned`` wins, the facing is the data set's to say
too, and a rotation more than an up axis is needed. SHREC'16 (CUTS, HOLES, CP2P) stands
along z and is not touched by any variant.
"""

from __future__ import annotations

from frame_sensitivity import FrameRows
from rules import variants_main

#: label -> the frame told to the network, (up_axis, front_axis): None (as stored); y up
#: (the shortest turn: FAUST's +z front to -y); y up and -z in front (+z to +y)
VARIANTS = {"given": None, "up": ("y", None), "up-turned": ("y", "-z")}
DEFAULT = "given"
MARGIN, SET_LOSS = 0.005, 0.01


class VariantRows(FrameRows):
    """``pair_row(matcher, pair, variants)`` for :func:`rules.variants_main`: each variant
    matches the pair as stored, with its frame told (one matcher per frame,
    :class:`frame_sensitivity.FrameRows`)."""

    def __call__(self, base, pair, variants: dict) -> dict:
        """``{"name", "iou": {label: IoU}, "seconds": {label: seconds}}`` of one pair."""
        from partialmatch.metrics import region_scores

        gt, areas = pair.gt_region(), pair.full_areas
        row = {"name": pair.name, "iou": {}, "seconds": {}}
        for label in variants:
            res = self.matcher(base, VARIANTS[label]).match(pair.full, pair.part, normalize=pair.norm is None)
            row["iou"][label] = region_scores(res.region, gt, areas)["iou"]
            row["seconds"][label] = res.seconds["total"]
        return row


def main(argv=None) -> int:
    return variants_main(argv, __doc__, VARIANTS, VariantRows(), DEFAULT, MARGIN, SET_LOSS)


if __name__ == "__main__":
    raise SystemExit(main())
