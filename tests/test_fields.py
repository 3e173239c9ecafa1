"""Neural fields: soft step, thresholds, the estimator on synthetic shapes with known
indicator functions, determinism, the two-field (partial-to-partial) fit."""

import numpy as np
import pytest

from partialmatch.fields import (FieldConfig, NeuralField, PairConfig, TwoFields, area_threshold, embed,
                                 random_anchors, region_scores, soft_step, step_point)
from partialmatch.geometry import get_operators
from partialmatch.mesh import vertex_areas
from partialmatch.synthetic import icosphere, random_rotation


@pytest.fixture(scope="module")
def sphere():
    m = icosphere(3)                      # 642 vertices
    return m, vertex_areas(m.vertices, m.faces)


@pytest.fixture(scope="module")
def big_sphere():
    m = icosphere(4)                      # 2562 vertices
    return m, vertex_areas(m.vertices, m.faces)


def _iou(pred, gt, areas):
    return region_scores(pred, gt, areas)["iou"]


def test_soft_step_printed_and_corrected():
    x = np.array([0.0, 0.1, 0.5, 1.0])
    printed = soft_step(x, 5.0, "printed")
    corrected = soft_step(x, 5.0, "corrected")
    assert printed[0] == pytest.approx(0.5 * (1 + np.tanh(-0.5)))        # ≈ 0.269, the printed formula's flaw
    assert printed[1] == pytest.approx(0.5)                                 # step at 1/(2α)
    assert corrected[2] == pytest.approx(0.5)                               # step at ½
    assert corrected[0] == pytest.approx(0.5 * (1 + np.tanh(-2.5)))
    assert step_point(5.0, "printed") == pytest.approx(0.1)
    assert step_point(5.0, "corrected") == pytest.approx(0.5)
    torch = pytest.importorskip("torch")
    assert np.allclose(soft_step(torch.tensor(x), 5.0, "corrected").numpy(), corrected)


def test_area_threshold_takes_largest_values_up_to_target():
    values = np.array([0.9, 0.1, 0.8, 0.5, 0.7])
    areas = np.array([1.0, 1.0, 1.0, 1.0, 1.0])
    mask, t = area_threshold(values, areas, 2.5)                           # needs 3 vertices to reach 2.5
    assert mask.tolist() == [True, False, True, False, True]
    assert t == pytest.approx(0.7)
    mask, _ = area_threshold(values, areas, 0.0)
    assert mask.sum() == 1                                                   # at least one vertex
    mask, _ = area_threshold(values, areas, 100.0)
    assert mask.all()


def test_region_scores_hand_made():
    pred = np.array([1, 1, 0, 0], bool)
    gt = np.array([1, 0, 1, 0], bool)
    a = np.array([1.0, 2.0, 3.0, 4.0])
    s = region_scores(pred, gt, a)
    assert s["precision"] == pytest.approx(1 / 3)
    assert s["recall"] == pytest.approx(1 / 4)
    assert s["iou"] == pytest.approx(1 / 6)


def test_embeddings_shapes_and_scale_invariance(sphere):
    m, areas = sphere
    ops = get_operators(m, k=15)
    for emb, d in (("lbo", 15), ("rff", 2 * 64), ("xyz", 3)):
        X = embed(FieldConfig(embedding=emb), m.vertices, ops, ops.mass)
        assert X.shape == (m.n_verts, d) and X.dtype == np.float32
    # rff and xyz see centred, area-normalised coordinates: scaling the shape changes nothing
    big = m.with_vertices(3.0 * m.vertices + 5.0)
    a_big = vertex_areas(big.vertices, big.faces)
    for emb in ("rff", "xyz"):
        cfg = FieldConfig(embedding=emb)
        assert np.allclose(embed(cfg, m.vertices, None, areas), embed(cfg, big.vertices, None, a_big), atol=1e-4)


@pytest.mark.parametrize("embedding", ["lbo", "rff", "xyz"])
def test_recovers_hemisphere_from_10_percent_anchors(big_sphere, embedding):
    m, areas = big_sphere
    gt = m.vertices[:, 2] > 0
    anchors = random_anchors(gt, 0.10, seed=0)
    est = NeuralField(FieldConfig(embedding=embedding)).fit(m, anchors, target_area=float(areas[gt].sum()))
    probs, region = est.predict()
    assert probs.shape == (m.n_verts,) and np.all((probs >= 0) & (probs <= 1))
    assert region.dtype == bool
    assert _iou(region, gt, areas) >= 0.9
    # the area rule: region area reaches the target, by less than one vertex too much
    assert areas[region].sum() >= areas[gt].sum() - 1e-12
    assert areas[region].sum() - areas[gt].sum() <= areas.max() + 1e-12


def test_complete_labels_bce_only_fits_cap(sphere):
    """Every vertex labelled, plain BCE, no area term (the Table 3 setting): f ≥ ½ is the cap."""
    m, areas = sphere
    gt = m.vertices[:, 0] > 0.3
    est = NeuralField(FieldConfig(loss="paper", threshold="half")).fit(m, gt)
    assert est.threshold_ == pytest.approx(0.5)
    assert _iou(est.region_, gt, areas) >= 0.9


def test_printed_h_threshold_is_its_step_point(sphere):
    m, areas = sphere
    gt = m.vertices[:, 2] > 0
    est = NeuralField(FieldConfig.paper(steps=20)).fit(m, random_anchors(gt, 0.1), target_area=0.5 * areas.sum())
    assert est.threshold_ == pytest.approx(0.1)
    assert np.array_equal(est.region_, est.probabilities_ >= 0.1)


def test_deterministic_given_seed(sphere):
    m, areas = sphere
    gt = m.vertices[:, 1] > 0
    anchors = random_anchors(gt, 0.1, seed=1)
    cfg = FieldConfig(steps=30, batch=256, embedding="rff")
    a = NeuralField(cfg).fit(m, anchors, 0.5 * areas.sum()).probabilities_
    b = NeuralField(cfg).fit(m, anchors, 0.5 * areas.sum()).probabilities_
    c = NeuralField(cfg.with_(seed=1)).fit(m, anchors, 0.5 * areas.sum()).probabilities_
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_region_at_a_larger_area_grows_the_fitted_region(sphere):
    """region_at(target) is the fitted region; a larger area keeps it and adds the next
    largest values, up to the area asked for (within one vertex)."""
    m, areas = sphere
    gt = m.vertices[:, 2] > 0.2
    target = float(areas[gt].sum())
    est = NeuralField(FieldConfig(steps=30)).fit(m, random_anchors(gt, 0.2), target_area=target)
    assert np.array_equal(est.region_at(target), est.region_)
    big = est.region_at(1.3 * target)
    assert big[est.region_].all() and big.sum() > est.region_.sum()
    assert 1.3 * target <= areas[big].sum() < 1.3 * target + areas.max()
    assert est.probabilities_[big].min() >= est.probabilities_[~big].max()
    with pytest.raises(RuntimeError, match="fit"):
        NeuralField().region_at(1.0)


def test_operators_input_matches_mesh_input(sphere):
    m, _ = sphere
    gt = m.vertices[:, 2] > 0.2
    anchors = random_anchors(gt, 0.2)
    cfg = FieldConfig(steps=20)
    from_mesh = NeuralField(cfg).fit(m, anchors, 0.3).probabilities_
    from_ops = NeuralField(cfg).fit(get_operators(m, k=15), anchors, 0.3).probabilities_
    assert np.allclose(from_mesh, from_ops)


def test_input_errors(sphere):
    m, _ = sphere
    ops = get_operators(m, k=15)
    with pytest.raises(ValueError, match="coordinates"):
        NeuralField(FieldConfig(embedding="xyz")).fit(ops, np.ones(m.n_verts))
    with pytest.raises(ValueError, match="shape"):
        NeuralField().fit(m, np.ones(m.n_verts - 1))
    with pytest.raises(ValueError, match="empty"):
        NeuralField().fit(m, np.zeros(m.n_verts))
    with pytest.raises(ValueError, match="unknown loss"):
        NeuralField(FieldConfig(loss="nope")).fit(m, np.ones(m.n_verts))
    with pytest.raises(RuntimeError):
        NeuralField().predict()


def test_bf16_close_to_float32(sphere):
    torch = pytest.importorskip("torch")
    m, areas = sphere
    gt = m.vertices[:, 2] > 0
    anchors = random_anchors(gt, 0.1)
    ref = NeuralField(FieldConfig()).fit(m, anchors, float(areas[gt].sum())).region_
    try:
        fast = NeuralField(FieldConfig(bf16=True)).fit(m, anchors, float(areas[gt].sum())).region_
    except RuntimeError as exc:          # no bf16 kernels on this CPU
        pytest.skip(str(exc))
    assert abs(_iou(fast, gt, areas) - _iou(ref, gt, areas)) <= 0.03
    del torch


def test_two_fields_find_equal_overlaps(sphere):
    """Two spheres (one rotated), anchors on 10% of a hemisphere of each: the joint
    fit gives both regions the same area and keeps them inside the hemispheres (the
    region size, with no target area, is only set by λ2 against the BCE negatives).

    The paper's formula (printed h) is pinned here: with the corrected h, h'(0) ≈ 0.07,
    so λ2 cannot grow a region from sparse anchors and this fit keeps only ~6% of the
    hemisphere (the p2p default's business, see docs/fields.md)."""
    m1, areas = sphere
    R = random_rotation(3)
    m2 = m1.with_vertices(m1.vertices @ R.T)
    gt1 = m1.vertices[:, 2] > 0
    gt2 = gt1.copy()                                # same vertices, rotated shape
    a1, a2 = random_anchors(gt1, 0.1, 0), random_anchors(gt2, 0.1, 1)
    tf = TwoFields(PairConfig(field=FieldConfig(loss="paper", h="printed", steps=150))).fit(m1, a1, m2, a2)
    (p1, r1), (p2, r2) = tf.predict()
    for r, gt in ((r1, gt1), (r2, gt2)):
        s = region_scores(r, gt, areas)
        assert s["precision"] >= 0.9 and s["iou"] >= 0.5
    assert abs(tf.soft_areas_[0] - tf.soft_areas_[1]) <= 0.05 * tf.soft_areas_[0]
    assert abs(areas[r1].sum() - areas[r2].sum()) <= 0.05 * areas[r1].sum()


def test_real_cuts_pair_ten_percent_anchors(data_root):
    from partialmatch.datasets import load_pair
    from partialmatch.mesh import total_area

    pair = load_pair("shrec16-cuts", "cuts_cat_shape_1", data_dir=data_root)
    gt = pair.gt_region()
    est = NeuralField().fit(pair.full, random_anchors(gt, 0.1, 0), target_area=total_area(pair.part))
    assert region_scores(est.region_, gt, pair.full_areas)["iou"] >= 0.85


def _fake_results(embs):
    pairs = [{"name": "a", "precision": 1.0, "recall": 0.5, "iou": 0.5, "seconds": 0.1, "anchors": 3}]
    return {e: {"precision": 1.0, "recall": 0.5, "iou": 0.5, "seconds_per_fit": 0.1, "pairs": pairs} for e in embs}


def test_represent_summary_keys():
    from partialmatch.fields import format_represent_table, represent_summary

    one = represent_summary(_fake_results(["lbo"]))
    assert {"precision", "recall", "iou", "seconds_per_fit", "pairs"} <= set(one) and one["iou"] == 0.5
    several = represent_summary(_fake_results(["lbo", "xyz"]))
    assert several["iou"] == {"lbo": 0.5, "xyz": 0.5} and "pairs" not in several
    table = format_represent_table(_fake_results(["lbo", "xyz"]))
    assert len(table.splitlines()) == 3 and "s/fit" in table.splitlines()[0]


def test_represent_command_takes_several_embeddings(monkeypatch):
    import partialmatch.fields as fields
    from partialmatch.cli import main

    seen = {}
    monkeypatch.setattr(fields, "run_represent", lambda **kw: seen.update(kw) or 0)
    assert main(["represent", "--dataset", "shrec16-cuts", "--embedding", "lbo", "rff,xyz", "--limit", "2"]) == 0
    assert seen["embeddings"] == ["lbo", "rff", "xyz"] and seen["limit"] == 2


def test_represent_command_on_one_real_pair(data_root, tmp_path, capsys):
    import json

    from partialmatch.cli import main

    out = tmp_path / "r.json"
    assert main(["represent", "--dataset", "shrec16-cuts", "--data-dir", str(data_root), "--embedding", "xyz",
                 "--limit", "1", "--anchor-fraction", "0.1", "--quiet", "--json", str(out)]) == 0
    assert "xyz" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    for key in ("precision", "recall", "iou", "seconds_per_fit"):
        assert 0.0 <= doc[key] and doc[key] == doc["embeddings"]["xyz"][key]
    assert [p["name"] for p in doc["pairs"]] == ["cuts_cat_shape_1"] and doc["iou"] >= 0.85


def test_level_region_is_the_level_set_held_within_the_bounds():
    from partialmatch.fields import FieldConfig, level_region

    probs = np.array([0.9, 0.8, 0.6, 0.4, 0.2])
    areas = np.ones(5)                               # level set {0.9, 0.8, 0.6}: area 3
    cfg = FieldConfig()
    np.testing.assert_array_equal(level_region(probs, areas, cfg, 1.0, 5.0), probs >= 0.5)
    np.testing.assert_array_equal(level_region(probs, areas, cfg, 4.0, 5.0), probs >= 0.4)   # grown to 4
    np.testing.assert_array_equal(level_region(probs, areas, cfg, 1.0, 2.0), probs >= 0.8)   # shrunk to 2
    np.testing.assert_array_equal(level_region(probs, areas, cfg, 1.0, 1.0), probs >= 0.9)   # fixed area
    with pytest.raises(ValueError, match="min_area"):
        level_region(probs, areas, cfg, 2.0, 1.0)


def test_level_set_area_sums_the_areas_at_or_above_the_half_step():
    from partialmatch.fields import FieldConfig, level_set_area

    probs = np.array([0.9, 0.5, 0.49, 0.1, 0.7])
    areas = np.array([1.0, 2.0, 4.0, 8.0, 16.0])
    assert level_set_area(probs, areas, FieldConfig()) == pytest.approx(19.0)          # h corrected: f >= 1/2
    assert level_set_area(probs, areas, FieldConfig(h="printed", alpha=5.0)) == pytest.approx(31.0)   # f >= 0.1


def test_adam_is_torchs_adam():
    """The fields' Adam gives torch.optim.Adam's parameters, bit for bit, over steps
    where one parameter gets no gradient on some of them."""
    import torch

    from partialmatch.fields import _Adam

    def run(make_opt):
        torch.manual_seed(0)
        net = torch.nn.Sequential(torch.nn.Linear(5, 16), torch.nn.ReLU(), torch.nn.Linear(16, 1))
        extra = torch.nn.Parameter(torch.ones(3))
        opt = make_opt(list(net.parameters()) + [extra])
        g = torch.Generator().manual_seed(1)
        for step in range(25):
            opt.zero_grad()
            x = torch.randn(64, 5, generator=g)
            loss = (net(x) ** 2).mean() + (0 if step % 3 else (extra ** 2).sum())
            loss.backward()
            opt.step()
        return [p.detach().clone() for p in list(net.parameters()) + [extra]]

    ours = run(lambda ps: _Adam(ps, lr=3e-3))
    theirs = run(lambda ps: torch.optim.Adam(ps, lr=3e-3))
    for a, b in zip(ours, theirs):
        assert torch.equal(a, b)


def test_a_field_fit_does_not_import_torch_dynamo():
    """A field fit in a fresh process leaves torch._dynamo unimported (importing it took
    about 3 s per process, once per `match` or `demo`)."""
    import subprocess
    import sys

    code = ("import sys, numpy as np\n"
            "from partialmatch.fields import FieldConfig, NeuralField\n"
            "from partialmatch.synthetic import icosphere\n"
            "s = icosphere(2)\n"
            "NeuralField(FieldConfig(steps=3, k=8)).fit(s, s.vertices[:, 2] > 0.5, target_area=1.0)\n"
            "print('torch._dynamo' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "False"


def test_k_for_scales_the_eigenvectors_with_the_region_s_area():
    """``k_area``: ``k`` down to the area fraction ``k_area``, ``k · k_area / fraction``
    below it, at most ``k_max``; without it ``k`` whatever the fraction."""
    assert FieldConfig().k_for(0.01) == 15
    cfg = FieldConfig(k_area=0.5)
    assert [cfg.k_for(a) for a in (1.0, 0.5, 0.25, 0.1, 0.01)] == [15, 15, 30, 60, 60]
    assert FieldConfig(k_area=0.5, k_max=40).k_for(0.1) == 40
    assert cfg.k_for(None) == 15
    assert (FieldConfig().most_k, cfg.most_k) == (15, 60)
    # never fewer than k, even with k_max below it
    assert FieldConfig(k=30, k_area=0.5, k_max=20).k_for(0.05) == 30 == FieldConfig(k=30, k_area=0.5, k_max=20).most_k


def test_a_finer_field_draws_a_thin_band_that_fifteen_eigenvectors_blur(big_sphere):
    """A band of 4 % of the sphere, every vertex of it labelled: 15 eigenvectors (harmonics
    of degree 3 and less) cannot hold a level set that thin; the field scaled with the
    band's area (``k_area = 0.5``: 60 eigenvectors) draws it."""
    m, areas = big_sphere
    gt = (m.vertices[:, 2] > 0.0) & (m.vertices[:, 2] < 0.12)
    target = float(areas[gt].sum())
    assert 0.03 < target / areas.sum() < 0.05
    coarse = NeuralField(FieldConfig()).fit(m, gt, target_area=target)
    fine = NeuralField(FieldConfig(k_area=0.5)).fit(m, gt, target_area=target)
    assert (coarse.k_, fine.k_) == (15, 60)
    assert _iou(fine.region_, gt, areas) >= 0.98
    assert _iou(fine.region_, gt, areas) >= _iou(coarse.region_, gt, areas) + 0.04


def test_k_area_takes_at_most_the_operators_eigenvectors(big_sphere):
    m, areas = big_sphere
    gt = (m.vertices[:, 2] > 0.0) & (m.vertices[:, 2] < 0.12)
    ops = get_operators(m, k=30)
    est = NeuralField(FieldConfig(k_area=0.5)).fit(ops, gt, target_area=float(areas[gt].sum()))
    assert est.k_ == 30
    # a region of half the shape or more keeps k
    half = m.vertices[:, 2] > 0
    assert NeuralField(FieldConfig(k_area=0.5)).fit(ops, half, target_area=float(areas[half].sum())).k_ == 15
