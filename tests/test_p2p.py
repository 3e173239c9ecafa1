"""Partial-to-partial matching: pair lists, the overlap ground truth, the anchor
rule, and an end-to-end match on two overlapping parts of a sphere."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from partialmatch.correspondence import Correspondence
from partialmatch.errors import DatasetError
from partialmatch.fields import PairConfig
from partialmatch.metrics import region_scores
from partialmatch.p2p import (P2PAnchorConfig, P2PMatcher, default_pair_list, overlap_fractions, overlap_masks,
                              p2p_anchors, read_pair_list, transfer_region, write_pair_list)
from partialmatch.synthetic import icosphere, submesh
from scripts import load_benchmark


# ------------------------------------------------------------------ pair lists

def test_pair_list_comments_blank_lines(tmp_path):
    f = tmp_path / "pairs.txt"
    f.write_text("# header\n\ncuts_cat_shape_1 cuts_cat_shape_7   # a comment\n\t\n"
                 "cuts_dog_shape_2\tcuts_dog_shape_3\n#cuts_x_shape_1 cuts_x_shape_2\n")
    assert read_pair_list(f) == [("cuts_cat_shape_1", "cuts_cat_shape_7"), ("cuts_dog_shape_2", "cuts_dog_shape_3")]


@pytest.mark.parametrize("bad", ["cuts_cat_shape_1\n", "a b c\n", "a a\n"])
def test_pair_list_bad_line_names_file_and_line(tmp_path, bad):
    f = tmp_path / "bad.txt"
    f.write_text("# ok\ncuts_cat_shape_1 cuts_cat_shape_2\n" + bad)
    with pytest.raises(DatasetError) as e:
        read_pair_list(f)
    assert "line 3" in str(e.value) and "bad.txt" in str(e.value)


def test_pair_list_missing_file(tmp_path):
    with pytest.raises(DatasetError, match="not found"):
        read_pair_list(tmp_path / "nope.txt")


def test_pair_list_roundtrip(tmp_path):
    pairs = [("a1", "b1"), ("a2", "b2")]
    f = write_pair_list(tmp_path / "p.txt", pairs, header="two lines\nof header")
    assert read_pair_list(f) == pairs
    assert f.read_text().startswith("# two lines\n# of header\n")


def test_shipped_lists_parse_and_are_disjoint():
    train, test = read_pair_list(default_pair_list("train")), read_pair_list(default_pair_list("test"))
    assert len(train) + len(test) == 300 and len(test) == 60
    assert not set(train) & set(test)
    folds = [read_pair_list(default_pair_list(f"test_fold{f}")) for f in range(3)]
    assert sorted(p for f in folds for p in f) == sorted(test)


# ------------------------------------------------------------------ overlap ground truth

def _two_caps(level: int = 3, lo: float = -0.3, hi: float = 0.3):
    """The null shape (a sphere) and two overlapping parts: x > lo and x < hi."""
    null = icosphere(level)
    x = null.vertices[:, 0]
    p1 = submesh(null, x > lo, name="p1")
    p2 = submesh(null, x < hi, name="p2")
    c1 = Correspondence.from_vertex_indices(p1.vertex_map, null.n_verts)
    c2 = Correspondence.from_vertex_indices(p2.vertex_map, null.n_verts)
    return null, p1, c1, p2, c2


def test_overlap_masks_exact_on_submeshes():
    null, p1, c1, p2, c2 = _two_caps()
    o1, o2 = overlap_masks(null, p1, c1, p2, c2)
    np.testing.assert_array_equal(o1, np.isin(p1.vertex_map, p2.vertex_map))
    np.testing.assert_array_equal(o2, np.isin(p2.vertex_map, p1.vertex_map))
    f1, f2 = overlap_fractions(p1, o1, p2, o2)
    assert 0.3 < f1 < 0.6 and 0.3 < f2 < 0.6           # the band |x| < 0.3 of a unit sphere


def test_overlap_disjoint_parts_is_empty():
    null, p1, c1, p2, c2 = _two_caps(lo=0.5, hi=-0.5)
    o1, o2 = overlap_masks(null, p1, c1, p2, c2)
    assert not o1.any() and not o2.any()


def test_partial_to_partial_ground_truth_exact_on_submeshes():
    """Two submeshes of one sphere: every overlap vertex of part 1 maps to the part-2
    vertex that is the same sphere vertex; the rest is unmatched."""
    from partialmatch.correspondence import partial_to_partial

    null, p1, c1, p2, c2 = _two_caps()
    o1, _ = overlap_masks(null, p1, c1, p2, c2)
    corr = partial_to_partial(null, c1, c2, o1)
    assert corr.n_full == p2.n_verts
    np.testing.assert_array_equal(corr.matched, o1)
    idx = corr.vertices[o1, 0]
    np.testing.assert_array_equal(p2.vertex_map[idx], p1.vertex_map[o1])
    with pytest.raises(ValueError, match="shape"):
        partial_to_partial(null, c1, c2, o1[:-1])


def test_cp2p_training_pairs(data_root):
    """The `cp2p` data set: same-fold pairs of the shipped training list, one fold per
    pair, and a ground truth whose matched points agree on the null shape."""
    from partialmatch.datasets import default_split, list_pairs, load_pairs
    from partialmatch.training import default_split_path, read_split

    names = list_pairs("cp2p", data_root)
    train = {f"{a}+{b}" for a, b in read_pair_list(default_pair_list("train"))}
    assert names and set(names) <= train
    cuts = read_split(default_split_path())
    split = default_split("cp2p", names)
    assert all(split[n] == cuts[a] == cuts[b] for n in names for a, b in [n.split("+")])
    from partialmatch.datasets import load_pair

    pair = next(iter(load_pairs("cp2p", data_root, names=names[:1])))
    a, b = names[0].split("+")
    pa, pb = load_pair("shrec16-cuts", a, data_root), load_pair("shrec16-cuts", b, data_root)
    np.testing.assert_array_equal(pair.part.vertices, pa.part.vertices)   # part = shape a, full = shape b
    np.testing.assert_array_equal(pair.full.vertices, pb.part.vertices)
    m = pair.corr.matched
    assert 0.05 < m.mean() < 0.95
    xa = pa.corr.points(pa.full.vertices)[m]
    xb = pb.corr.points(pb.full.vertices)[pair.corr.vertices[m, 0]]
    from partialmatch.mesh import mean_edge_length

    assert np.median(np.linalg.norm(xa - xb, axis=1)) < 2 * mean_edge_length(pa.full)


def test_cp2p_all_is_every_training_pair_and_only_for_fold_all(data_root):
    """`cp2p-all`: every line of the shipped training list (cross-fold pairs included),
    so training it for one fold is refused before any data is read."""
    from partialmatch.datasets import list_pairs
    from partialmatch.errors import PartialMatchError
    from partialmatch.training import train

    train_list = [f"{a}+{b}" for a, b in read_pair_list(default_pair_list("train"))]
    every = list_pairs("cp2p-all", data_root)
    assert every == train_list and set(list_pairs("cp2p", data_root)) < set(every)
    with pytest.raises(PartialMatchError, match="--fold all"):
        train(dataset="cp2p-all", data_dir=data_root, fold=0, out="never_written.pt")


def test_transfer_region_barycentric_and_unmatched():
    # three partial vertices: on a region vertex, half on it, mostly off; one unmatched
    corr = Correspondence(np.array([[0, 0, 0], [0, 1, 2], [0, 1, 2], [-1, -1, -1]]),
                          np.array([[1, 0, 0], [0.5, 0.25, 0.25], [0.2, 0.4, 0.4], [0, 0, 0]]), n_full=3)
    region = np.array([True, False, False])
    np.testing.assert_array_equal(transfer_region(corr, region), [True, True, False, False])


# ------------------------------------------------------------------ anchor rule

def test_anchors_identical_features_mark_every_vertex():
    F = np.random.default_rng(0).normal(size=(200, 16))
    a = p2p_anchors(F, F.copy(), P2PAnchorConfig(threshold=0.9))
    assert a.mask1.all() and a.mask2.all()
    np.testing.assert_array_equal(np.sort(a.pairs[:, 0]), np.arange(200))
    np.testing.assert_array_equal(a.pairs[:, 0], a.pairs[:, 1])
    np.testing.assert_allclose(a.similarity, 1.0, atol=1e-5)


def test_anchors_shared_rows_are_the_overlap():
    rng = np.random.default_rng(1)
    F1 = rng.normal(size=(300, 32))
    idx = rng.choice(300, 80, replace=False)
    F2 = np.concatenate([F1[idx] * 3.0, rng.normal(size=(120, 32))])   # scale does not matter (cosine)
    a = p2p_anchors(F1, F2, P2PAnchorConfig(threshold=0.95))
    np.testing.assert_array_equal(np.flatnonzero(a.mask1), np.sort(idx))
    np.testing.assert_array_equal(np.flatnonzero(a.mask2), np.arange(80))


def test_anchors_threshold_fallback_keeps_most_similar():
    rng = np.random.default_rng(2)
    F1, F2 = rng.normal(size=(50, 8)), rng.normal(size=(40, 8))
    a = p2p_anchors(F1, F2, P2PAnchorConfig(threshold=0.9999, min_anchors=5))
    assert a.mask1.sum() >= 1 and a.mask2.sum() >= 1 and a.notes


def test_anchors_too_few_mutual_pairs_without_threshold():
    """Fewer mutual pairs than ``min_anchors`` with no threshold: one-sided nearest
    neighbours are added, and the one note says so (no "similarity >= None")."""
    F1 = np.array([[1.0, 0.0], [0.9, 0.1]])
    F2 = np.array([[1.0, 0.0], [0.95, 0.05], [0.99, 0.01]])
    a = p2p_anchors(F1, F2, P2PAnchorConfig(threshold=None, min_anchors=2))
    assert len(a.notes) == 1 and "one-sided" in a.notes[0] and "None" not in a.notes[0]
    assert a.mask2.sum() >= 2


def test_anchors_centre_makes_a_common_offset_irrelevant():
    """A large feature component shared by every vertex makes every raw cosine ~1
    (as with trained DiffusionNet features); centring removes it, so the threshold
    separates the shared rows again."""
    rng = np.random.default_rng(3)
    F1 = rng.normal(size=(200, 16))
    idx = rng.choice(200, 50, replace=False)
    F2 = np.concatenate([F1[idx] + 0.05 * rng.normal(size=(50, 16)), rng.normal(size=(100, 16))])
    off = np.full(16, 40.0)
    raw = p2p_anchors(F1 + off, F2 + off, P2PAnchorConfig(threshold=0.95, centre=False))
    cen = p2p_anchors(F1 + off, F2 + off, P2PAnchorConfig(threshold=0.95, centre=True))
    assert raw.similarity.min() > 0.99                       # every mutual pair passes: no selection
    assert set(np.flatnonzero(cen.mask2)) <= set(range(50))  # centred: only the shared rows
    assert cen.mask2[:50].mean() > 0.9


def test_relative_regions_follow_anchor_density():
    from partialmatch.p2p import relative_regions

    f = np.array([0.1, 0.12, 0.09, 0.02, 0.0, 0.11])
    m = np.array([True, False, False, False, False, True])
    r1, r2 = relative_regions((f, 10 * f), (m, m), rho=0.5)
    np.testing.assert_array_equal(r1, [True, True, True, False, False, True])
    np.testing.assert_array_equal(r1, r2)                    # scale-free: same level set


# ------------------------------------------------------------------ end to end

class _ParentFeatures:
    """Features read off the parent sphere's vertex: identical on shared vertices."""

    name = "parent"
    k_operators = 30

    def __init__(self, n_parent: int, d: int = 24, seed: int = 0):
        self.F = np.random.default_rng(seed).normal(size=(n_parent, d))

    def __call__(self, mesh, ops):
        return self.F[mesh.vertex_map]


def test_end_to_end_overlap_of_two_caps():
    null, p1, c1, p2, c2 = _two_caps()
    o1, o2 = overlap_masks(null, p1, c1, p2, c2)
    pc = PairConfig()
    m = P2PMatcher(_ParentFeatures(null.n_verts), anchors=P2PAnchorConfig(threshold=0.9), pair=pc)
    res = m.match(p1, p2)
    for a, o in zip(res.anchors, (o1, o2)):  # exact features: the anchors lie in the overlap and nearly cover it
        assert not (a & ~o).any() and a.sum() >= 0.9 * o.sum(), (a.sum(), o.sum())   # (σ 0.02 drops a few at the cut)
    for k, (o, shape) in enumerate(((o1, res.shapes[0]), (o2, res.shapes[1]))):
        from partialmatch.mesh import vertex_areas

        s = region_scores(res.regions[k], o, vertex_areas(shape.vertices, shape.faces))
        assert s["iou"] > 0.8, (k, s)
    assert set(res.seconds) >= {"operators", "features", "anchors", "field", "total"}


def test_cli_match_p2p_wks(tmp_path):
    from partialmatch.cli import main
    from partialmatch.io import write_mesh

    null, p1, _, p2, _ = _two_caps()
    f1, f2 = write_mesh(tmp_path / "a.off", p1), write_mesh(tmp_path / "b.off", p2)
    out = tmp_path / "out"
    assert main(["match", str(f1), str(f2), "--p2p", "--features", "wks", "--out", str(out)]) == 0
    r1 = np.loadtxt(out / "region1.txt")
    assert r1.shape == (p1.n_verts,) and set(np.unique(r1)) <= {0, 1}
    assert (out / "region2.txt").exists() and (out / "p2p.png").exists()


def test_cli_match_p2p_reposes_with_network_features_unless_off(tmp_path, capsys):
    """``match --p2p`` re-poses shape 2 by default with a network, says so, and
    ``--repose off`` matches once; a bad value is a one-line error."""
    import json

    from partialmatch.cli import main
    from partialmatch.io import write_mesh

    null, p1, _, p2, _ = _two_caps()
    f1, f2 = write_mesh(tmp_path / "a.off", p1), write_mesh(tmp_path / "b.off", p2)
    notes = {}
    for flag in ([], ["--repose", "off"], ["--repose", "5x1"]):
        capsys.readouterr()
        assert main(["match", str(f1), str(f2), "--p2p", "--checkpoint", "synthetic", "--json", *flag]) == 0
        out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        notes[" ".join(flag)] = [n for n in out["notes"] if n.startswith("re-posed")]
        assert ("repose" in out["seconds"]) == bool(notes[" ".join(flag)])
    assert notes[""] and notes[""][0].startswith("re-posed 2×") and "10 eigenvectors" in notes[""][0]
    assert notes["--repose off"] == []
    assert notes["--repose 5x1"][0].startswith("re-posed 1×") and "5 eigenvectors" in notes["--repose 5x1"][0]
    assert main(["match", str(f1), str(f2), "--p2p", "--checkpoint", "synthetic", "--repose", "x"]) == 2


def test_bench_cp2p_unknown_name(tmp_path, data_root):
    from partialmatch.p2p import run_benchmark

    f = tmp_path / "p.txt"
    f.write_text("cuts_cat_shape_1 cuts_nosuch_shape_2\n")
    with pytest.raises(DatasetError, match="cuts_nosuch_shape_2"):
        run_benchmark(f, data_dir=data_root, features="wks", progress=False, log=lambda s: None)


def test_shipped_pairs_overlap_in_range(data_root):
    from partialmatch.p2p import ShapeStore, gt_overlap

    store = ShapeStore(data_root)
    a, b = read_pair_list(default_pair_list("test"))[0]
    o1, o2 = gt_overlap(store, a, b)
    f = overlap_fractions(store.get(a).part, o1, store.get(b).part, o2)
    assert all(0.1 <= x <= 0.9 for x in f)


def test_consistency_filter_drops_wrong_pairs_between_two_parts():
    """Two overlapping caps of a sphere: pairs of the same sphere vertex on both caps,
    plus 15 % pairs between far-apart vertices. The symmetric filter keeps most true
    pairs, drops most wrong ones, and marks only ends of kept pairs."""
    from partialmatch.anchors import ConsistencyConfig
    from partialmatch.p2p import P2PAnchors, consistent_p2p_anchors, normalize_two

    null, p1, c1, p2, c2 = _two_caps(level=4)
    p1, p2, _ = normalize_two(p1, p2)
    shared = np.intersect1d(p1.vertex_map, p2.vertex_map)
    rng = np.random.default_rng(0)
    true = rng.choice(shared, 120, replace=False)
    good = np.stack([np.searchsorted(p1.vertex_map, true), np.searchsorted(p2.vertex_map, true)], axis=1)
    x1, x2 = p1.vertices[:, 0], p2.vertices[:, 0]
    bad = np.stack([rng.choice(np.flatnonzero(x1 > np.quantile(x1, 0.8)), 20),
                    rng.choice(np.flatnonzero(x2 < np.quantile(x2, 0.2)), 20)], axis=1)
    pairs = np.concatenate([good, bad])
    m1, m2 = np.zeros(p1.n_verts, bool), np.zeros(p2.n_verts, bool)
    m1[pairs[:, 0]] = m2[pairs[:, 1]] = True
    anc = P2PAnchors(m1, m2, pairs, np.ones(len(pairs)))
    out = consistent_p2p_anchors(p1, p2, anc, ConsistencyConfig(sigma=0.05, slack=1.0))
    kept = {tuple(p) for p in out.pairs.tolist()}
    assert np.mean([tuple(p) in kept for p in good.tolist()]) > 0.8
    assert np.mean([tuple(p) in kept for p in bad.tolist()]) < 0.2
    assert set(np.flatnonzero(out.mask1)) == set(out.pairs[:, 0].tolist())
    assert set(np.flatnonzero(out.mask2)) == set(out.pairs[:, 1].tolist())
    assert len(out.similarity) == len(out.pairs)


def test_spreading_grows_both_masks_inside_the_overlap():
    """Two caps of a sphere overlapping in a wide band, correct pairs on a few band
    vertices: spreading (with a residual bound) marks most of the band on both caps and
    little outside it; without a bound it refuses (every vertex would be sent somewhere)."""
    from partialmatch.anchors import SpreadConfig
    from partialmatch.p2p import P2PAnchors, normalize_two, spread_p2p_anchors

    null, p1, c1, p2, c2 = _two_caps(level=4, lo=-0.5, hi=0.5)
    p1, p2, _ = normalize_two(p1, p2)
    shared = np.intersect1d(p1.vertex_map, p2.vertex_map)
    true = np.random.default_rng(0).choice(shared, 40, replace=False)
    pairs = np.stack([np.searchsorted(p1.vertex_map, true), np.searchsorted(p2.vertex_map, true)], axis=1)
    m1, m2 = np.zeros(p1.n_verts, bool), np.zeros(p2.n_verts, bool)
    m1[pairs[:, 0]] = m2[pairs[:, 1]] = True
    anc = P2PAnchors(m1, m2, pairs, np.ones(len(pairs)))
    out = spread_p2p_anchors(p1, p2, anc, SpreadConfig(max_residual=0.05))   # inside: ~0.03, outside: ~0.1
    for mask, before, part in ((out.mask1, m1, p1), (out.mask2, m2, p2)):
        overlap = np.isin(part.vertex_map, shared)
        assert not (before & ~mask).any()                          # only adds
        assert mask[overlap].mean() > 0.7                          # most of the band
        assert overlap[mask].mean() > 0.9                          # and little else
    with pytest.raises(ValueError, match="max_residual"):
        spread_p2p_anchors(p1, p2, anc, SpreadConfig())


@pytest.mark.parametrize("text,expected", [("none", None), ("0.08", (0.08, 1)), ("0.12x2", (0.12, 2)), (" 0.08X3 ", (0.08, 3))])
def test_parse_spread(text, expected):
    from partialmatch.p2p import parse_spread

    got = parse_spread(text)
    assert (got if got is None else (got.max_residual, got.rounds)) == expected


@pytest.mark.parametrize("bad", ["abc", "0.08x", "0.08x0", "x2"])
def test_parse_spread_rejects(bad):
    from partialmatch.errors import PartialMatchError
    from partialmatch.p2p import parse_spread

    with pytest.raises(PartialMatchError, match="spreading"):
        parse_spread(bad)


def test_prepared_anchors_are_computed_once_per_rule_and_stage():
    """A rule's anchors are reused (the same object, the same seconds); a rule that
    differs only in its later stages shares the earlier ones; each result owns its
    anchor masks."""
    null, p1, _, p2, _ = _two_caps()
    m = P2PMatcher(_ParentFeatures(null.n_verts))
    prep = m.prepare(p1, p2)
    rule = m.anchor_config
    anc, sec = prep.anchors(rule)
    assert prep.anchors(rule) == (anc, sec) and prep.anchors(rule)[0] is anc
    mutual = prep.anchors(rule.every_mutual_pair())[0]
    assert prep._memo[replace(rule, spread=None, consistency=None)][0] is mutual
    np.testing.assert_array_equal(mutual.pairs, p2p_anchors(prep.F1, prep.F2, rule).pairs)
    res = m.match_prepared(prep, use_field=False)
    res.anchors[0][:] = False
    assert anc.mask1.any()


def test_the_filter_and_both_spreadings_share_the_pairs_graph_distances():
    """Each shape's graph-distance rows are computed once for the pair, and the anchors
    are those of fresh distances for every call."""
    from partialmatch.p2p import consistent_p2p_anchors, spread_p2p_anchors

    null, p1, _, p2, _ = _two_caps()
    m = P2PMatcher(_ParentFeatures(null.n_verts))
    prep = m.prepare(p1, p2)
    rule = m.anchor_config
    shared = prep.anchors(rule)[0]
    d1, d2 = prep.distances
    assert d1.computed < d1.asked and d2.computed < d2.asked
    mutual = prep.anchors(rule.every_mutual_pair())[0]
    alone = spread_p2p_anchors(prep.shape1, prep.shape2,
                               consistent_p2p_anchors(prep.shape1, prep.shape2, mutual, rule.consistency),
                               rule.spread)
    np.testing.assert_array_equal(shared.mask1, alone.mask1)
    np.testing.assert_array_equal(shared.mask2, alone.mask2)


def test_equal_area_regions_give_both_shapes_one_area_by_largest_field_values():
    from partialmatch.p2p import equal_area_regions

    f1, f2 = np.array([0.9, 0.8, 0.7, 0.6, 0.5, 0.1]), np.array([0.2, 0.95, 0.9, 0.3, 0.85, 0.1, 0.05])
    A1, A2 = np.ones(6), np.full(7, 0.5)
    r1 = np.array([1, 1, 1, 1, 1, 0], bool)           # area 5
    r2 = np.array([0, 1, 1, 0, 1, 0, 0], bool)        # area 1.5
    m1, m2 = equal_area_regions((f1, f2), (A1, A2), (r1, r2), "min")
    np.testing.assert_array_equal(m1, [1, 1, 0, 0, 0, 0])                  # 2 ≥ 1.5: the first to reach it
    np.testing.assert_array_equal(m2, r2)
    m1, m2 = equal_area_regions((f1, f2), (A1, A2), (r1, r2), "mean")     # 3.25
    np.testing.assert_array_equal(m1, [1, 1, 1, 1, 0, 0])
    np.testing.assert_array_equal(m2, [1, 1, 1, 1, 1, 1, 1])             # 3.5 ≥ 3.25, the whole shape
    with pytest.raises(ValueError, match="equal_area"):
        equal_area_regions((f1, f2), (A1, A2), (r1, r2), "max")



def test_a_rule_needs_the_margin_on_the_mean_and_no_set_far_below():
    rules = load_benchmark("rules")
    d = "default"
    assert rules.verdict({d: [0.6, 0.6, 0.6], "a": [0.61, 0.6, 0.6]}, d) == d              # +0.0033 on the mean
    assert rules.verdict({d: [0.6, 0.6, 0.6], "a": [0.62, 0.6, 0.6]}, d) == "a"            # +0.0067
    assert rules.verdict({d: [0.6, 0.6, 0.6], "a": [0.64, 0.6, 0.585]}, d) == d            # a set 0.015 below
    assert rules.verdict({d: [0.6, 0.6, 0.6], "a": [0.62, 0.6, 0.6], "b": [0.6, 0.6, 0.6]}, d) == "a"
    assert rules.verdict({d: [0.6], "a": [0.6]}, d) == d                                    # ties: the default


def test_p2p_anchor_rule_labels_its_rules_as_the_tune_writes_them():
    rule = load_benchmark("p2p_anchor_rule")
    assert rule.rule_label({"sigma": 0.1, "slack": 1.0}, {"max_residual": 0.08, "rounds": 2}) == rule.DEFAULT
    assert rule.rule_label(None, None) == "none none"


def test_a_rule_with_costs_takes_the_cheapest_label_near_the_best_that_passes():
    rules = load_benchmark("rules")
    d = "off"
    runs = {d: [0.80, 0.80], "dear": [0.82, 0.82], "cheap": [0.819, 0.819], "cheaper": [0.81, 0.81]}
    order = [d, "cheaper", "cheap", "dear"]
    assert rules.verdict(runs, d) == "dear"
    assert rules.verdict(runs, d, cheapest_first=order, tolerance=0.002) == "cheap"     # 0.001 below the best
    assert rules.verdict(runs, d, cheapest_first=order, tolerance=0.015) == "cheaper"
    runs["cheaper"] = [0.84, 0.785]                                                     # near, but a set 0.015 below
    assert rules.verdict(runs, d, cheapest_first=order, tolerance=0.5) == "cheap"
    assert rules.verdict({d: [0.8], "a": [0.803]}, d, cheapest_first=[d, "a"], tolerance=0.01) == d


# ------------------------------------------------------------------ re-posing shape 2

def test_map2_is_the_pairs_partners_then_the_spreadings_placement():
    """``map2`` places shape 2 on shape 1: the mutual pairs' partners, and after
    spreading from a few true pairs, most of the overlap, at the true images (the two
    caps share the parent's vertices)."""
    from partialmatch.anchors import SpreadConfig
    from partialmatch.p2p import _anchors_of_pairs, normalize_two, spread_p2p_anchors

    null, p1, _, p2, _ = _two_caps(level=4, lo=-0.5, hi=0.5)
    p1, p2, _ = normalize_two(p1, p2)
    shared = np.intersect1d(p1.vertex_map, p2.vertex_map)
    true = np.random.default_rng(0).choice(shared, 40, replace=False)
    pairs = np.stack([np.searchsorted(p1.vertex_map, true), np.searchsorted(p2.vertex_map, true)], axis=1)
    anc = _anchors_of_pairs(pairs, np.ones(len(pairs)), p1.n_verts, p2.n_verts, ())
    np.testing.assert_array_equal(np.flatnonzero(anc.map2 >= 0), np.sort(pairs[:, 1]))
    np.testing.assert_array_equal(anc.map2[pairs[:, 1]], pairs[:, 0])
    out = spread_p2p_anchors(p1, p2, anc, SpreadConfig(max_residual=0.05))
    ok = out.map2 >= 0
    assert ok[pairs[:, 1]].all() and ok.sum() > 0.7 * len(shared), (ok.sum(), len(shared))
    from partialmatch.mesh import mean_edge_length

    err = np.linalg.norm(null.vertices[p1.vertex_map[out.map2[ok]]] - null.vertices[p2.vertex_map[ok]], axis=1)
    assert np.median(err) < 2 * mean_edge_length(null), (np.median(err), mean_edge_length(null))


class _RecordingFeatures(_ParentFeatures):
    """:class:`_ParentFeatures` that records the coordinates it was called with."""

    def __init__(self, n_parent: int):
        super().__init__(n_parent)
        self.seen = []

    def __call__(self, mesh, ops):
        self.seen.append(mesh.vertices.copy())
        return super().__call__(mesh, ops)


def test_reposing_moves_shape_2_towards_shape_1():
    """Shape 2 is the parent cap bent away (each vertex lifted by a smooth bump); re-posed,
    its features are extracted from coordinates much nearer its true images on shape 1,
    shape 1's are not extracted again, and the result says so. With ``repose=None`` one
    pass; the matcher's default is :data:`P2P_REPOSE`."""
    from partialmatch.matching import RePose
    from partialmatch.p2p import P2P_REPOSE, normalize_two

    null, p1, _, p2, _ = _two_caps(level=4, lo=-0.5, hi=0.5)
    p1, p2, _ = normalize_two(p1, p2)
    bent = p2.with_vertices(p2.vertices + np.array([0.0, 0.0, 0.15]) * np.exp(-4 * p2.vertices[:, :1] ** 2))
    feats = _RecordingFeatures(null.n_verts)
    m = P2PMatcher(feats, repose=RePose(k=10))
    prep = m.prepare(p1, bent, normalize=False)
    assert len(feats.seen) == 2
    res = m.match_prepared(prep)
    assert len(feats.seen) == 3 and "repose" in res.seconds
    assert any("re-posed 1×" in n for n in res.notes)
    truth = prep.shape1.vertices[np.searchsorted(p1.vertex_map, p2.vertex_map[np.isin(p2.vertex_map, p1.vertex_map)])]
    inside = np.isin(p2.vertex_map, p1.vertex_map)
    before = np.linalg.norm(bent.vertices[inside] - truth, axis=1).mean()
    after = np.linalg.norm(feats.seen[2][inside] - truth, axis=1).mean()
    assert after < 0.5 * before, (before, after)
    one = m.match_prepared(prep, repose=None)
    assert len(feats.seen) == 3 and "repose" not in one.seconds
    assert P2PMatcher(feats).repose is P2P_REPOSE
    again = m.match_prepared(prep)                           # the re-posed pass is computed once per pair
    assert len(feats.seen) == 3
    np.testing.assert_array_equal(again.regions[0], res.regions[0])


@pytest.mark.parametrize("text,expected", [("off", None), ("10", (10, 1)), ("5x2", (5, 2))])
def test_parse_repose(text, expected):
    from partialmatch.p2p import P2P_REPOSE, parse_repose

    got = parse_repose(text)
    assert (got if got is None else (got.k, got.rounds)) == expected
    assert parse_repose(None) is P2P_REPOSE
    from partialmatch.errors import PartialMatchError

    with pytest.raises(PartialMatchError, match="re-posing"):
        parse_repose("ten")


def test_p2p_anchor_rule_labels_reposing_and_falls_back_to_one_round():
    rule = load_benchmark("p2p_anchor_rule")
    rules = load_benchmark("rules")
    base = ({"sigma": 0.02, "slack": 1.0}, {"max_residual": 0.04, "rounds": 2})
    assert rule.rule_label(*base) == "0.02/1 0.04x2"
    assert rule.rule_label(*base, {"k": 10, "strength": 1.0, "rounds": 2}) == "0.02/1 0.04x2 r10x2"
    gated = rule.rule_label(*base, {"k": 10, "strength": 1.0, "rounds": 2}, {"score": "distortion", "margin": 1.5})
    assert gated == "0.02/1 0.04x2 r10x2 gdistortion:1.5" and rule.by_rounds({gated: [0.7]}) == [gated]
    d = "0.02/1 0.04x2"
    runs = {d: [0.70, 0.70, 0.70], d + " r5x1": [0.70, 0.71, 0.70], d + " r10x1": [0.71, 0.71, 0.71],
            d + " r10x2": [0.7115, 0.7115, 0.7115]}
    fallback = rule.by_rounds(runs)
    assert fallback == [d + " r10x1", d + " r5x1", d + " r10x2"]
    assert rules.verdict(runs, d, cheapest_first=fallback, tolerance=rule.ROUNDS_TOLERANCE) == d + " r10x1"     # 0.0015 below two rounds
    runs[d + " r10x2"] = [0.72, 0.72, 0.72]
    assert rules.verdict(runs, d, cheapest_first=rule.by_rounds(runs), tolerance=rule.ROUNDS_TOLERANCE) == d + " r10x2"
    runs = {d + " r10x2": [0.7, 0.7], d + " r10x3": [0.71, 0.71], d + " r5x2": [0.7085, 0.7085]}   # the fourth rule
    assert rules.verdict(runs, d + " r10x2", cheapest_first=rule.by_rounds(runs), tolerance=0.002) == d + " r5x2"


class _ScrambledAfterMoving(_ParentFeatures):
    """The parent sphere's features for the shapes as prepared, random ones for a moved
    shape 2: a re-posing that ruins the features."""

    def __init__(self, n_parent: int):
        super().__init__(n_parent)
        self.calls = 0

    def __call__(self, mesh, ops):
        self.calls += 1
        F = super().__call__(mesh, ops)
        return F if self.calls <= 2 else np.random.default_rng(self.calls).normal(size=F.shape)


@pytest.mark.parametrize("gate", ["distortion", "anchors"])
def test_a_gate_undoes_a_reposing_that_ruins_the_anchors_and_keeps_a_harmless_one(gate):
    from partialmatch.matching import RePose
    from partialmatch.p2p import RePoseGate, parse_gate

    null, p1, _, p2, _ = _two_caps(level=4, lo=-0.5, hi=0.5)
    g = parse_gate(gate)
    assert g == RePoseGate(gate, 1.0)
    bad = P2PMatcher(_ScrambledAfterMoving(null.n_verts), repose=RePose(k=10, rounds=1), repose_gate=g)
    prep = bad.prepare(p1, p2)
    first = prep.anchors(bad.anchor_config)[0]
    anc, sec, notes = bad.anchors(prep)
    assert anc is first and any(n.startswith("re-posing undone") for n in notes), notes
    ungated = bad.anchors(prep, gate=None)[0]
    assert ungated is not first and ungated.mask2.sum() < first.mask2.sum()
    good = P2PMatcher(_ParentFeatures(null.n_verts), repose=RePose(k=10, rounds=1), repose_gate=g)
    notes = good.anchors(good.prepare(p1, p2))[2]
    assert not any(n.startswith("re-posing undone") for n in notes)


@pytest.mark.parametrize("bad", ["distance", "anchors:0", "distortion:x"])
def test_parse_gate_rejects(bad):
    from partialmatch.errors import PartialMatchError
    from partialmatch.p2p import parse_gate

    assert parse_gate("none") is None and parse_gate("distortion:1.5").margin == 1.5
    with pytest.raises(PartialMatchError, match="gate"):
        parse_gate(bad)


def test_repose_gate_checks_its_settings_when_made():
    from partialmatch.p2p import RePoseGate

    for bad in ({"score": "distance"}, {"margin": 0.0}):
        with pytest.raises(ValueError, match="RePoseGate"):
            RePoseGate(**bad)


@pytest.mark.parametrize("move", ["1", "covered"])
def test_reposing_can_move_shape_1_instead(move):
    """``repose_move="1"`` moves shape 1 along its placement on shape 2 (``map1``), here
    bent away from the parent; ``"covered"`` moves the shape whose placement covers more
    of it: the wider cap 1, most of which overlaps cap 2."""
    from partialmatch.matching import RePose
    from partialmatch.p2p import normalize_two, placed_fraction

    null, p1, _, p2, _ = _two_caps(level=4, lo=-0.2, hi=0.5)
    p1, p2, _ = normalize_two(p1, p2)
    bent = p1.with_vertices(p1.vertices + np.array([0.0, 0.0, 0.15]) * np.exp(-4 * p1.vertices[:, :1] ** 2))
    feats = _RecordingFeatures(null.n_verts)
    m = P2PMatcher(feats, repose=RePose(k=10), repose_move=move)
    prep = m.prepare(bent, p2, normalize=False)
    first = prep.anchors(m.anchor_config)[0]
    if move == "covered":
        assert placed_fraction(first, prep, 1) > placed_fraction(first, prep, 2)
    res = m.match_prepared(prep)
    assert len(feats.seen) == 3 and feats.seen[2].shape == (p1.n_verts, 3)
    assert any(n.startswith("re-posed 1×: shape 1's") for n in res.notes), res.notes
    inside = np.isin(p1.vertex_map, p2.vertex_map)
    truth = prep.shape2.vertices[np.searchsorted(p2.vertex_map, p1.vertex_map[inside])]
    before = np.linalg.norm(bent.vertices[inside] - truth, axis=1).mean()
    after = np.linalg.norm(feats.seen[2][inside] - truth, axis=1).mean()
    assert after < 0.5 * before, (before, after)
    with pytest.raises(ValueError, match="repose_move"):
        P2PMatcher(feats, repose_move="neither")


def test_reposing_both_ways_fits_the_anchors_of_both():
    """``repose_move="both"``: each shape moved in its own rounds, the anchors of both
    (every anchor of either run), one feature pass more per round and shape."""
    from partialmatch.matching import RePose
    from partialmatch.p2p import union_anchors

    null, p1, _, p2, _ = _two_caps(level=4, lo=-0.5, hi=0.5)
    feats = _RecordingFeatures(null.n_verts)
    m = P2PMatcher(feats, repose=RePose(k=10), repose_move="both")
    prep = m.prepare(p1, p2)
    anc, _, notes = m.anchors(prep)
    assert len(feats.seen) == 4 and any("both ways" in n for n in notes)
    two, one = (m.anchors(prep, move=w)[0] for w in ("2", "1"))
    assert len(feats.seen) == 4                                    # the same re-posed passes, memoised
    np.testing.assert_array_equal(anc.mask1, two.mask1 | one.mask1)
    np.testing.assert_array_equal(anc.mask2, two.mask2 | one.mask2)
    u = union_anchors(two, one)
    assert len(u.pairs) == len(two.pairs) + len(one.pairs) and (u.map2 >= 0).sum() >= (two.map2 >= 0).sum()


class _Positions:
    """A coordinate-dependent extractor (like the xyz-input network): the positions,
    which decimation does not change (where the parent's vertex does not survive)."""

    k_operators = 30

    def __call__(self, mesh, ops):
        return np.asarray(mesh.vertices, dtype=float)


def test_shapes_over_max_verts_are_matched_decimated_and_the_results_carried_back():
    from partialmatch.mesh import vertex_areas

    null, p1, c1, p2, c2 = _two_caps(level=4)
    o1, o2 = overlap_masks(null, p1, c1, p2, c2)
    assert min(p1.n_verts, p2.n_verts) > 1500
    m = P2PMatcher(_Positions(), repose=None, cache=False, max_verts=800)
    prep = m.prepare(p1, p2, normalize=False)
    assert prep.given == (p1, p2) and [b.shape for b in prep.to_given] == [(p1.n_verts,), (p2.n_verts,)]
    assert max(prep.shape1.n_verts, prep.shape2.n_verts) <= 850
    # one factor for both: their relative density kept
    assert abs((prep.shape1.n_verts / p1.n_verts) / (prep.shape2.n_verts / p2.n_verts) - 1) < 0.1
    res = m.match_prepared(prep)
    assert res.shapes == (p1, p2) and any("matched decimated" in n for n in res.notes)
    for k, (shape, o) in enumerate(((p1, o1), (p2, o2))):
        assert res.regions[k].shape == res.probabilities[k].shape == res.anchors[k].shape == (shape.n_verts,)
        # each given vertex takes its nearest decimated vertex's value
        coarse = np.full(prep.to_given[k].max() + 1, np.nan)
        coarse[prep.to_given[k]] = res.probabilities[k]
        np.testing.assert_array_equal(res.probabilities[k], coarse[prep.to_given[k]])
        s = region_scores(res.regions[k], o, vertex_areas(shape.vertices, shape.faces))
        assert s["iou"] > 0.8, (k, s)
    for limit in (None, max(p1.n_verts, p2.n_verts)):      # no decimation: the shapes as given
        prep = P2PMatcher(_Positions(), repose=None, cache=False, max_verts=limit).prepare(p1, p2, normalize=False)
        assert prep.shape1 is p1 and prep.shape2 is p2 and prep.given == (None, None) and not prep.notes
    for bad in (0, -5, 1.5, "20000"):
        with pytest.raises(ValueError, match="max_verts"):
            P2PMatcher(_Positions(), max_verts=bad)


def test_cli_match_p2p_max_verts_writes_results_on_the_shapes_own_vertices(tmp_path, capsys):
    import json

    from partialmatch.cli import main
    from partialmatch.io import write_mesh

    null, p1, _, p2, _ = _two_caps()
    f1, f2 = write_mesh(tmp_path / "a.off", p1), write_mesh(tmp_path / "b.off", p2)
    out = tmp_path / "out"
    assert main(["match", str(f1), str(f2), "--p2p", "--features", "wks", "--max-verts", "300",
                 "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert any("matched decimated" in n for n in summary["notes"])
    for k, shape in ((1, p1), (2, p2)):
        assert np.loadtxt(out / f"region{k}.txt").shape == (shape.n_verts,)
        assert np.load(out / f"probabilities{k}.npy").shape == (shape.n_verts,)


def test_p2p_result_png_shows_the_shapes_turned_the_files_keep_their_frame(tmp_path, monkeypatch):
    """``view_rotation`` turns the meshes of ``p2p.png`` only, not the PLYs."""
    from partialmatch import viz
    from partialmatch.io import read_mesh
    from partialmatch.matching import up_rotation
    from partialmatch.p2p import P2PResult
    from partialmatch.synthetic import icosphere, submesh

    s1 = submesh(icosphere(2), icosphere(2).vertices[:, 1] > -0.2)
    s2 = submesh(icosphere(2), icosphere(2).vertices[:, 1] < 0.2)
    R = up_rotation("y")
    shown = []
    monkeypatch.setattr(viz, "plot_meshes", lambda panels, path, **kw: shown.extend(panels) or path)
    res = P2PResult(regions=(np.ones(s1.n_verts, bool), np.ones(s2.n_verts, bool)),
                    probabilities=(np.full(s1.n_verts, 0.5), np.full(s2.n_verts, 0.5)),
                    anchors=(np.zeros(s1.n_verts, bool), np.zeros(s2.n_verts, bool)), seconds={},
                    shapes=(s1, s2), view_rotation=R)
    files = res.save(tmp_path)
    np.testing.assert_allclose(shown[0][0].vertices, s1.vertices @ R.T, atol=1e-12)
    np.testing.assert_allclose(shown[2][0].vertices, s2.vertices @ R.T, atol=1e-12)
    np.testing.assert_allclose(read_mesh(files["ply1"], warn=False).vertices, s1.vertices, atol=1e-6)
