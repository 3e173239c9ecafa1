import numpy as np
import pytest

from partialmatch.anchors import AnchorConfig, find_anchors, similarity_stats


def _features(n=200, d=16, seed=0):
    return np.random.default_rng(seed).standard_normal((n, d)).astype(np.float32)


def test_identical_subset_features_give_exact_anchors():
    F = _features()
    part_idx = np.arange(40, 120)
    a = find_anchors(F, F[part_idx], AnchorConfig(rule="mnn"))
    expected = np.zeros(len(F), bool)
    expected[part_idx] = True
    np.testing.assert_array_equal(a.mask, expected)
    np.testing.assert_array_equal(a.nearest_full, part_idx)


def test_softmax_mass_sums_to_number_of_partial_vertices():
    F = _features()
    st = similarity_stats(F, F[:50], normalize=True, tau=0.1)
    assert st["mass"].sum() == pytest.approx(50, rel=1e-5)


def test_sharp_softmax_marks_the_part():
    F = _features()
    part_idx = np.arange(0, 60)
    a = find_anchors(F, F[part_idx], AnchorConfig(rule="softmax", normalize=True, tau=0.05, c=0.5))
    assert a.mask[part_idx].all() and not a.mask[100:].any()


def test_chunking_does_not_change_the_result():
    F = _features(300)
    P = F[::3] + 0.1 * _features(100, seed=1)
    big = similarity_stats(F, P, chunk_bytes=2 ** 30)
    small = similarity_stats(F, P, chunk_bytes=12 * 300 * 7)  # 7 columns per chunk
    for k in big:
        np.testing.assert_allclose(big[k], small[k], rtol=1e-5, atol=1e-6)


def test_no_anchors_lowers_c_and_says_so():
    F = _features()
    a = find_anchors(F, F[:20], AnchorConfig(rule="softmax", c=1e6, min_anchors=5))
    assert a.mask.sum() >= 5 and a.c_used < 1e6 and a.notes


def test_feature_size_mismatch_is_reported():
    with pytest.raises(ValueError, match="feature sizes"):
        find_anchors(_features(d=8), _features(d=16))


def _cut_pair():
    """A bent half of a sphere-like body (near-isometric to the half of the full body)."""
    from partialmatch.mesh import normalize_area
    from partialmatch.synthetic import articulated, bend, plane_cut, submesh

    full, _ = articulated(3)
    full = normalize_area(full)[0]
    part = submesh(full, plane_cut(full, [1.0, 0.2, 0.1], 0.1))
    return full, bend(part, 0.4, axis=1)


def _paired(mask, partner, n_part):
    """Anchors with given partners (the other fields are not used by the filter)."""
    from partialmatch.anchors import Anchors

    return Anchors(mask, mask.astype(float), np.zeros(n_part, np.int64), np.zeros(n_part), None, partner=partner)


def test_geometric_consistency_drops_wrong_anchors():
    """Correct pairs (a part vertex and where it came from) plus 15 % pairs to random
    far-away full vertices: the filter keeps most correct anchors and drops most wrong ones."""
    from partialmatch.anchors import ConsistencyConfig, consistent_anchors

    full, part = _cut_pair()
    rng = np.random.default_rng(0)
    part_idx = rng.choice(part.n_verts, 150, replace=False)
    true_full = part.vertex_map[part_idx]
    outside = np.setdiff1d(np.arange(full.n_verts), part.vertex_map)
    wrong_full = rng.choice(outside, 25, replace=False)
    wrong_part = rng.choice(part.n_verts, 25, replace=False)
    mask = np.zeros(full.n_verts, bool)
    mask[true_full] = mask[wrong_full] = True
    partner = np.zeros(full.n_verts, np.int64)
    partner[true_full], partner[wrong_full] = part_idx, wrong_part
    out = consistent_anchors(full, part, _paired(mask, partner, part.n_verts), ConsistencyConfig())
    assert out.mask[true_full].mean() > 0.8
    assert out.mask[wrong_full].mean() < 0.2
    assert not (out.mask & ~mask).any()          # only removes


def test_geometric_consistency_keeps_a_floor_and_says_so():
    from partialmatch.anchors import ConsistencyConfig, consistent_anchors

    full, part = _cut_pair()
    rng = np.random.default_rng(1)
    idx = rng.choice(full.n_verts, 30, replace=False)
    mask = np.zeros(full.n_verts, bool)
    mask[idx] = True
    partner = rng.integers(0, part.n_verts, full.n_verts)      # all pairs random
    out = consistent_anchors(full, part, _paired(mask, partner, part.n_verts),
                             ConsistencyConfig(keep=50.0, min_anchors=12))
    assert out.mask.sum() == 12 and any("most consistent" in n for n in out.notes)


def test_consistent_subset_keeps_everything_below_the_floor():
    from partialmatch.anchors import ConsistencyConfig, consistent_subset

    full, part = _cut_pair()
    keep, note = consistent_subset(full, part, np.arange(5), np.arange(5), ConsistencyConfig(min_anchors=10))
    assert keep.all() and note is None


def _geodesic_error(full, mapped, truth):
    """Mean graph distance on ``full`` between mapped and true vertices, over mapped ones."""
    from partialmatch.geometry import graph_distances

    ok = mapped >= 0
    D = graph_distances(full, np.unique(truth[ok]))
    row = {v: i for i, v in enumerate(np.unique(truth[ok]))}
    return float(np.mean([D[row[t], m] for t, m in zip(truth[ok], mapped[ok])]))


def test_multilateration_recovers_a_bent_cut_from_clustered_pairs():
    """Correct pairs on one small patch of a bent half body place every partial vertex
    near where it came from: the map's mean error is a small fraction of the shape's
    size (feature nearest neighbours are not needed)."""
    from partialmatch.anchors import SpreadConfig, multilateration_map

    full, part = _cut_pair()
    seed_v = int(np.argmax(part.vertices[:, 0]))
    d = np.linalg.norm(part.vertices - part.vertices[seed_v], axis=1)
    cluster = np.flatnonzero(d <= np.quantile(d, 0.25))            # a quarter of the part, clustered
    T, residual = multilateration_map(full, part, part.vertex_map[cluster], cluster, SpreadConfig())
    assert (T >= 0).all() and np.isfinite(residual).all()
    assert _geodesic_error(full, T, part.vertex_map) < 0.03            # full shape area 1; shuffled pairs: 0.3
    far = np.flatnonzero(d > np.quantile(d, 0.75))                       # the quarter farthest away
    assert _geodesic_error(full, T[far], part.vertex_map[far]) < 0.05


def test_multilateration_in_float32_places_the_part_as_float64_does():
    """The single-precision signature search (centred signatures) gives float64's image
    to nearly every partial vertex and the same mean error; a precision that is neither
    is refused."""
    from partialmatch.anchors import SpreadConfig, multilateration_map

    full, part = _cut_pair()
    cluster = np.arange(0, part.n_verts, 5)
    T64, r64 = multilateration_map(full, part, part.vertex_map[cluster], cluster, SpreadConfig(precision="float64"))
    T32, r32 = multilateration_map(full, part, part.vertex_map[cluster], cluster, SpreadConfig(precision="float32"))
    assert (T32 == T64).mean() > 0.95
    assert abs(_geodesic_error(full, T32, part.vertex_map) - _geodesic_error(full, T64, part.vertex_map)) < 1e-3
    assert np.allclose(r32[T32 == T64], r64[T32 == T64])      # residuals in float64 either way
    with pytest.raises(ValueError, match="precision"):
        SpreadConfig(precision="half")


def test_spread_anchors_cover_the_part_and_only_add():
    from partialmatch.anchors import SpreadConfig, spread_anchors

    full, part = _cut_pair()
    rng = np.random.default_rng(0)
    idx = rng.choice(part.n_verts, 20, replace=False)
    mask = np.zeros(full.n_verts, bool)
    mask[part.vertex_map[idx]] = True
    partner = np.zeros(full.n_verts, np.int64)
    partner[part.vertex_map[idx]] = idx
    anc = _paired(mask, partner, part.n_verts)
    out = spread_anchors(full, part, anc, SpreadConfig())
    truth = np.zeros(full.n_verts, bool)
    truth[part.vertex_map] = True
    assert not (anc.mask & ~out.mask).any()                              # only adds
    assert out.mask.sum() > 10 * anc.mask.sum()
    assert truth[out.mask].mean() > 0.9                                  # and inside the part
    assert out.spread_map is not None and out.spread_map.shape == (part.n_verts,)
    strict = spread_anchors(full, part, anc, SpreadConfig(max_residual=0.0))
    assert strict.mask.sum() < out.mask.sum()


def test_spread_needs_landmarks_in_each_part_component_and_says_so():
    from partialmatch.anchors import SpreadConfig, multilateration_map, spread_anchors
    from partialmatch.synthetic import merge

    full, part = _cut_pair()
    two = merge(part, part.with_vertices(part.vertices + 5.0))        # a second, unanchored component
    idx = np.arange(0, part.n_verts, 7)
    T, residual = multilateration_map(full, two, part.vertex_map[idx], idx, SpreadConfig())
    assert (T[:part.n_verts] >= 0).all() and (T[part.n_verts:] == -1).all()
    assert np.isinf(residual[part.n_verts:]).all()
    mask = np.zeros(full.n_verts, bool)
    mask[part.vertex_map[:2]] = True
    out = spread_anchors(full, part, _paired(mask, np.zeros(full.n_verts, np.int64), part.n_verts))
    assert (out.mask == mask).all() and any("not spread" in n for n in out.notes)


def test_a_second_round_of_spreading_only_adds_and_places_no_worse():
    """From correct pairs on a tenth of the part, a second round (landmarks drawn from
    the first round's map) keeps every first-round anchor and places the part at least
    as well (mean graph error 0.014 against 0.015 here)."""
    from partialmatch.anchors import SpreadConfig, spread_anchors

    full, part = _cut_pair()
    d = np.linalg.norm(part.vertices - part.vertices[int(np.argmax(part.vertices[:, 0]))], axis=1)
    cluster = np.flatnonzero(d <= np.quantile(d, 0.1))
    mask = np.zeros(full.n_verts, bool)
    mask[part.vertex_map[cluster]] = True
    partner = np.zeros(full.n_verts, np.int64)
    partner[part.vertex_map[cluster]] = cluster
    anc = _paired(mask, partner, part.n_verts)
    one, two = (spread_anchors(full, part, anc, SpreadConfig(rounds=r)) for r in (1, 2))
    assert not (one.mask & ~two.mask).any()
    e1, e2 = (_geodesic_error(full, o.spread_map, part.vertex_map) for o in (one, two))
    assert e2 <= e1 + 1e-9 and e2 < 0.03


def _sphere_with_two_consistent_sets():
    """A cap of a sphere with two sets of exactly isometric pairs: the true one (each
    partial vertex to where it came from), many but clustered in a small patch, and a
    wrong one (each partial vertex to its place after a rotation of the sphere), few but
    spread over the whole cap. Returns the meshes, the pairs and which are true."""
    from partialmatch.synthetic import icosphere, plane_cut, random_rotation, submesh
    from scipy.spatial import cKDTree

    full = icosphere(4)
    part = submesh(full, plane_cut(full, [0.0, 0.0, 1.0], 0.2))
    rng = np.random.default_rng(0)
    centre = part.vertices[np.argmax(part.vertices[:, 0])]           # a patch at the cap's edge
    near = np.flatnonzero(np.linalg.norm(part.vertices - centre, axis=1) < 0.35)
    true_part = rng.choice(near, min(120, near.size), replace=False)
    wrong_part = rng.choice(np.setdiff1d(np.arange(part.n_verts), near), 40, replace=False)
    R = random_rotation(3)
    _, wrong_full = cKDTree(full.vertices).query(part.vertices[wrong_part] @ R.T)
    pf = np.r_[part.vertex_map[true_part], wrong_full]
    pp = np.r_[true_part, wrong_part]
    return full, part, pf, pp, np.r_[np.ones(true_part.size, bool), np.zeros(wrong_part.size, bool)]


def test_competing_consistent_sets_keep_the_larger_one():
    """With one candidate the filter keeps the set that dominates its farthest-point
    samples (the wide, wrong one); weighing competing sets keeps the one with more pairs."""
    from partialmatch.anchors import ConsistencyConfig, consistent_subset

    full, part, pf, pp, true = _sphere_with_two_consistent_sets()     # radius 1: sigma 0.2 is 0.06 sqrt(area)
    one, _ = consistent_subset(full, part, pf, pp, ConsistencyConfig(sigma=0.2, slack=1.0))
    three, _ = consistent_subset(full, part, pf, pp, ConsistencyConfig(sigma=0.2, slack=1.0, candidates=3))
    assert one[~true].mean() > 0.8 and one[true].mean() < 0.5
    assert three[true].mean() > 0.9 and three[~true].mean() < 0.1


def _sphere_cap_and_map(flip: np.ndarray):
    """A sphere, its cap beyond x = 0.3, and the map of the cap to the sphere's vertices
    nearest its vertices with their coordinates multiplied by ``flip`` ``(3,)``."""
    from partialmatch.synthetic import icosphere, plane_cut, submesh

    sphere = icosphere(3)
    cap = submesh(sphere, plane_cut(sphere, [1.0, 0.0, 0.0], 0.3))
    return sphere, cap, np.array([int(np.argmin(np.linalg.norm(sphere.vertices - v * flip, axis=1)))
                                  for v in cap.vertices])


def test_map_distortion_is_zero_for_isometries_and_large_for_a_scramble():
    """The true map of a bent cut (near-isometric) distorts little; the same cut mapped
    to its mirror image on a symmetric sphere not at all (a symmetric placement is an
    isometry too); a shuffled map a lot; too few mapped vertices cannot be judged."""
    from partialmatch.anchors import map_distortion

    full, part = _cut_pair()
    true = part.vertex_map
    assert map_distortion(full, part, true) < 0.1
    shuffled = np.random.default_rng(0).permutation(true)
    assert map_distortion(full, part, shuffled) > 0.4
    sphere, cap, mirror = _sphere_cap_and_map(np.array([-1.0, 1.0, 1.0]))
    own = map_distortion(sphere, cap, cap.vertex_map)      # paths the cut lengthens: a little
    assert own < 0.01 and abs(map_distortion(sphere, cap, mirror) - own) < 1e-9
    assert map_distortion(full, part, np.r_[true[:2], np.full(part.n_verts - 2, -1)]) == np.inf


def test_map_reversal_tells_a_mirror_image_from_the_right_placement():
    """A cap of a sphere mapped to itself, or turned by a rotation, keeps its
    orientation; mapped to its mirror image (as isometric as the right placement) it
    reverses every triangle; a scramble reverses some; the part moved rigidly changes
    nothing; too few mapped vertices cannot be judged."""
    from partialmatch.anchors import map_reversal
    from partialmatch.mesh import rotated_about_centroid

    sphere, cap, mirror = _sphere_cap_and_map(np.array([-1.0, 1.0, 1.0]))
    _, _, turned = _sphere_cap_and_map(np.array([-1.0, -1.0, 1.0]))        # a half turn about z
    assert map_reversal(sphere, cap, cap.vertex_map) == 0.0 and map_reversal(sphere, cap, turned) == 0.0
    assert map_reversal(sphere, cap, mirror) == 1.0
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert map_reversal(sphere, rotated_about_centroid(cap, R), mirror) == 1.0
    scramble = map_reversal(sphere, cap, np.random.default_rng(0).permutation(cap.vertex_map))
    assert 0.2 < scramble < 0.8
    full, part = _cut_pair()
    assert map_reversal(full, part, part.vertex_map) < 0.1          # bent, not mirrored
    assert np.isnan(map_reversal(sphere, cap, np.r_[mirror[:2], np.full(cap.n_verts - 2, -1)]))


@pytest.mark.parametrize("shape", [(1000, 37), (1003, 5), (17, 3), (15, 4), (1, 2)])
def test_max_over_rows_is_numpys_max_with_first_ties(shape):
    """Values and arg-max of every column as numpy's ``max``/``argmax(axis=0)``, ties to
    the first row, for row counts that are and are not multiples of the block."""
    from partialmatch.anchors import max_over_rows

    rng = np.random.default_rng(0)
    for S in (rng.standard_normal(shape).astype(np.float32), rng.integers(0, 3, shape).astype(np.float32)):
        v, i = max_over_rows(S)
        np.testing.assert_array_equal(v, S.max(axis=0))
        np.testing.assert_array_equal(i, S.argmax(axis=0))


@pytest.mark.parametrize("n", [2048, 5003])
def test_block_maxima_in_two_threads_are_the_same_numbers(n):
    """Column maxima (first row on ties, also across the two halves), row arg-maxima and
    row maxima of a block, sought in two threads, are those of one thread."""
    from concurrent.futures import ThreadPoolExecutor

    from partialmatch.anchors import block_maxima

    rng = np.random.default_rng(0)
    for S in (rng.standard_normal((n, 40)).astype(np.float32), rng.integers(0, 3, (n, 40)).astype(np.float32)):
        one = block_maxima(S)
        with ThreadPoolExecutor(1) as pool:
            two = block_maxima(S, pool)
        for a, b in zip(one, two):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(two[0], S.max(axis=0))
        np.testing.assert_array_equal(two[1], S.argmax(axis=0))
        np.testing.assert_array_equal(two[2], S.argmax(axis=1))


def test_similarity_pass_in_numpy_is_the_torch_pass():
    """The CPU pass (numpy) and the pass on another device (torch, run here on the CPU)
    find the same nearest neighbours and, to float32 rounding, the same similarities
    and softmax mass."""
    from partialmatch.anchors import _prepare, _similarity_stats_torch

    F, P = _features(300), _features(120, seed=1)
    st = similarity_stats(F, P, tau=0.1, chunk_bytes=12 * 300 * 7)
    ref = _similarity_stats_torch(_prepare(F, True), _prepare(P, True), 0.1, 12 * 300 * 7, True)
    for k in ("nn_full", "nn_part"):
        np.testing.assert_array_equal(st[k], ref[k])
    for k in ("nn_full_sim", "nn_part_sim", "mass"):
        np.testing.assert_allclose(st[k], ref[k], rtol=1e-5, atol=1e-6)
