"""The field scaled with the region's size (``FieldConfig(k_area=0.5)``) against the
default 15 eigenvectors on thin bands of a sphere, by how densely the band is labelled
(docs/fields.md, "The field's resolution scaled with the region's size").

    .venv/bin/python benchmarks/field_resolution_sphere.py

Each band ``lo < z < hi`` of the 2,562-vertex icosphere is labelled on a random fraction
of its vertices (seeds 0 and 1; 1.0: every vertex) and the field fitted with the band's
area as target; prints the IoU of each fit (a few seconds on one thread).
"""

from __future__ import annotations

BANDS = ((0.0, 0.12), (0.0, 0.2), (0.3, 0.42))
FRACTIONS = (0.2, 0.6, 1.0)


def main() -> None:
    from partialmatch.fields import FieldConfig, NeuralField, random_anchors
    from partialmatch.mesh import vertex_areas
    from partialmatch.metrics import region_scores
    from partialmatch.synthetic import icosphere

    m = icosphere(4)
    areas = vertex_areas(m.vertices, m.faces)
    print("labelled  band         area   seed   k  IoU (k = 15)   k  IoU (k_area = 0.5)")
    for fraction in FRACTIONS:
        for lo, hi in BANDS:
            gt = (m.vertices[:, 2] > lo) & (m.vertices[:, 2] < hi)
            target = float(areas[gt].sum())
            for seed in (0, 1):
                anchors = random_anchors(gt, fraction, seed=seed)
                fits = [NeuralField(cfg).fit(m, anchors, target_area=target)
                        for cfg in (FieldConfig(), FieldConfig(k_area=0.5))]
                cells = "  ".join(f"{f.k_:2d}  {region_scores(f.region_, gt, areas)['iou']:.3f}       " for f in fits)
                print(f"{fraction:8.1f}  {lo:.2f}-{hi:.2f}  {target / areas.sum():.3f}  {seed:4d}  {cells}")


if __name__ == "__main__":
    main()
