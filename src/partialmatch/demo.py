"""``partialmatch demo``: the whole pipeline on a pair the code builds itself.

The full shape is a six-limbed articulated shape (:func:`partialmatch.synthetic.articulated`)
in its rest pose; the part is a plane cut of a re-posed copy (pose 0 of the
``synthetic`` data set, which no training pair uses). Its ground truth is exact,
so the demo prints precision, recall and IoU of the region it finds.
"""

from __future__ import annotations

from pathlib import Path


#: the demo pair: pose and cut of :func:`partialmatch.datasets.synthetic.make_pair`
DEMO_POSE, DEMO_CUT = 0, 0


#: the shipped DiffusionNet trained on the ``synthetic`` data set (docs/features.md)
DEMO_CHECKPOINT = "synthetic"


def run_demo(out: str | Path = "partialmatch-demo", features: str = "network", checkpoint=None,
             device: str = "cpu") -> int:
    from partialmatch.datasets.synthetic import make_pair
    from partialmatch.io import write_mesh
    from partialmatch.matching import LOW_MUTUAL_FRACTION, NetworkFeatures, PartialMatcher, WKSFeatures
    from partialmatch.metrics import region_scores

    out = Path(out)
    full, part, gt = make_pair(DEMO_POSE, DEMO_CUT)
    print(f"demo pair: full shape {full.n_verts} vertices, part (a cut of a re-posed copy) {part.n_verts} vertices")
    if features == "wks":
        extractor = WKSFeatures()
    else:
        from partialmatch.training import checkpoint_path

        ckpt = checkpoint_path(checkpoint or DEMO_CHECKPOINT)
        extractor = NetworkFeatures(ckpt, device=device)
        print(f"features: DiffusionNet checkpoint {ckpt}")
    matcher = PartialMatcher(extractor, device=device)
    res = matcher.match(full, part)
    files = res.save(out)
    write_mesh(out / "full.off", full)
    write_mesh(out / "part.off", part)
    from partialmatch.mesh import vertex_areas

    a = vertex_areas(res.full.vertices, res.full.faces)
    s_anchor = region_scores(res.anchors, gt, a)
    s = region_scores(res.region, gt, a)
    print(f"anchors alone:   precision {s_anchor['precision']:.3f}  recall {s_anchor['recall']:.3f}  IoU {s_anchor['iou']:.3f}")
    print(f"anchors + field: precision {s['precision']:.3f}  recall {s['recall']:.3f}  IoU {s['iou']:.3f}")
    print(f"confidence: {res.mutual_fraction:.1%} of the part's vertices in mutual nearest-neighbour pairs"
          + (f" (under {LOW_MUTUAL_FRACTION:.0%}: likely wrong)" if LOW_MUTUAL_FRACTION is not None else ""))
    print("seconds: " + ", ".join(f"{k} {v:.2f}" for k, v in res.seconds.items()))
    for n in res.notes:
        print(f"note: {n}")
    from partialmatch.viz import plot_meshes

    gt_png = plot_meshes([(res.full, gt.astype(float), "ground truth"),
                          (res.full, res.region.astype(float), f"found region (IoU {s['iou']:.2f})"),
                          (res.full, res.anchors.astype(float), f"anchors ({int(res.anchors.sum())})")],
                         out / "ground_truth.png", suptitle="demo: where the part lies on the full shape")
    print(f"wrote {out}/ (full.off, part.off, region.txt, probabilities.npy, map.map, full_region.ply)")
    print(f"pictures: {files['png']} (the match), {gt_png} (against the ground truth)")
    return 0
