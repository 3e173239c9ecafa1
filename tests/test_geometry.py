import numpy as np
import pytest

from partialmatch.errors import MeshError
from partialmatch.geometry import compute_operators, get_operators, generalized_eigenpairs, laplacian
from partialmatch.synthetic import grid, icosphere, merge


@pytest.fixture(scope="module")
def sphere_ops():
    return compute_operators(icosphere(5), k=16)


def test_sphere_eigenvalues_are_l_l_plus_1_with_multiplicities(sphere_ops):
    # unit sphere: eigenvalue l(l+1) with multiplicity 2l+1 -> 0, 2 (x3), 6 (x5), 12 (x7)
    expected = np.concatenate([np.full(2 * l + 1, l * (l + 1.0)) for l in range(4)])
    ev = sphere_ops.evals
    assert abs(ev[0]) < 1e-8
    np.testing.assert_allclose(ev[1:], expected[1:], rtol=0.01)


def test_eigenvectors_are_mass_orthonormal(sphere_ops):
    G = sphere_ops.evecs.T @ (sphere_ops.mass[:, None] * sphere_ops.evecs)
    np.testing.assert_allclose(G, np.eye(sphere_ops.k), atol=1e-8)


def test_eigenpairs_satisfy_generalized_problem(sphere_ops):
    ops = sphere_ops
    R = ops.L @ ops.evecs - (ops.mass[:, None] * ops.evecs) * ops.evals
    assert np.abs(R).max() < 1e-6 * max(1.0, np.abs(ops.L.diagonal()).max())


def test_unit_square_dirichlet_eigenvalues():
    ops = compute_operators(grid(60), k=6, boundary="dirichlet")
    expected = np.sort([np.pi ** 2 * (m * m + n * n) for m in range(1, 5) for n in range(1, 5)])[:6]
    np.testing.assert_allclose(ops.evals, expected, rtol=0.02)
    # boundary values are zero
    from partialmatch.mesh import boundary_vertices
    assert np.abs(ops.evecs[boundary_vertices(grid(60))]).max() == 0.0


def test_unit_square_neumann_eigenvalues():
    ops = compute_operators(grid(60), k=5, boundary="neumann")
    expected = [0.0, np.pi ** 2, np.pi ** 2, 2 * np.pi ** 2, 4 * np.pi ** 2]
    np.testing.assert_allclose(ops.evals[1:], expected[1:], rtol=0.02)
    assert abs(ops.evals[0]) < 1e-8


def test_two_components_have_two_zero_eigenvalues():
    a = icosphere(3)
    b = icosphere(3, radius=0.5).with_vertices(icosphere(3, radius=0.5).vertices + [3.0, 0, 0])
    ops = compute_operators(merge(a, b), k=6)
    assert np.sum(np.abs(ops.evals) < 1e-6) == 2
    assert ops.evals[2] > 0.5


def test_signs_are_deterministic():
    m = icosphere(3)
    e1 = compute_operators(m, k=8).evecs
    e2 = compute_operators(m, k=8).evecs
    np.testing.assert_array_equal(e1, e2)
    i = np.argmax(np.abs(e1), axis=0)
    assert np.all(e1[i, np.arange(8)] > 0)


def test_too_few_vertices_is_a_mesh_error():
    with pytest.raises(MeshError, match="fewer than"):
        compute_operators(icosphere(0), k=20)


def test_robust_laplacian_agrees_on_a_good_mesh():
    m = icosphere(3)
    a = compute_operators(m, k=4, laplacian_kind="cotan").evals
    b = compute_operators(m, k=4, laplacian_kind="robust").evals
    np.testing.assert_allclose(a[1:], b[1:], rtol=0.02)


def test_small_mesh_dense_fallback():
    L, mass = laplacian(icosphere(1))
    ev, vec = generalized_eigenpairs(L, mass, 10)
    assert vec.shape == (42, 10) and ev[0] < 1e-8 and np.all(np.diff(ev) >= -1e-9)


def test_cache_round_trip_and_corruption(tmp_path):
    from partialmatch.cache import Cache
    cache = Cache(tmp_path / "c")
    m = icosphere(3)
    a = get_operators(m, k=8, cache=cache)
    files = list((tmp_path / "c").glob("*.npz"))
    assert len(files) == 1
    b = get_operators(m, k=8, cache=cache)
    np.testing.assert_array_equal(a.evecs, b.evecs)
    assert (a.L != b.L).nnz == 0
    files[0].write_bytes(b"garbage")
    c = get_operators(m, k=8, cache=cache)
    np.testing.assert_allclose(np.abs(c.evecs), np.abs(a.evecs), atol=1e-10)
    # different parameters -> different entry
    get_operators(m, k=8, boundary="dirichlet", cache=cache)
    assert len(list((tmp_path / "c").glob("*.npz"))) == 2


def test_graph_distances_on_a_grid_and_across_components():
    from partialmatch.geometry import graph_distances

    g = grid(10, size=1.0)                                   # vertex (i, j) is index 11 i + j
    D = graph_distances(g, [0])
    assert D.shape == (1, g.n_verts)
    assert D[0, 10] == pytest.approx(1.0)                    # along an edge row: exact
    assert D[0, 120] >= np.sqrt(2) - 1e-9                    # never shorter than the straight line
    assert D[0, 120] <= 2.0 + 1e-9                           # never longer than the Manhattan path
    two = merge(g, g.with_vertices(g.vertices + [3.0, 0, 0]))
    D2 = graph_distances(two, [0, g.n_verts])
    assert np.isinf(D2[0, g.n_verts:]).all() and np.isinf(D2[1, :g.n_verts]).all()
    assert (graph_distances(two, [0], unreachable=7.0)[0, g.n_verts:] == 7.0).all()


def test_graph_distances_are_the_shortest_paths_of_the_undirected_edge_graph():
    """On a bumpy sphere, the same numbers as scipy's undirected shortest paths of the
    edge graph, and symmetric between sources."""
    from scipy.sparse.csgraph import shortest_path

    from partialmatch.geometry import edge_graph, graph_distances

    s = icosphere(3)
    s = s.with_vertices(s.vertices * (1 + 0.1 * np.sin(5 * s.vertices[:, :1])))
    src = np.arange(0, s.n_verts, 37)
    D = graph_distances(s, src)
    np.testing.assert_array_equal(D, shortest_path(edge_graph(s), method="D", directed=False, indices=src))
    np.testing.assert_allclose(D[:, src], D[:, src].T, rtol=1e-12)


def test_graph_distance_rows_are_computed_once_and_are_the_same_numbers():
    """GraphDistances gives graph_distances' numbers bit for bit, in the order asked
    (repeats included), computes a row only the first time it is asked for, keeps at
    most max_bytes of rows (the least recently used go first) and hands out copies."""
    from partialmatch.geometry import GraphDistances, graph_distances

    g = grid(10, size=1.0)
    two = merge(g, g.with_vertices(g.vertices + [3.0, 0, 0]))
    dist = GraphDistances(two)
    first = dist([5, 0, 5, 130], unreachable=9.0)
    np.testing.assert_array_equal(first, graph_distances(two, [5, 0, 5, 130], unreachable=9.0))
    assert (dist.computed, dist.asked) == (3, 4)
    first[:] = -1.0                                          # the caller's copy
    again = dist([130, 7, 0])
    np.testing.assert_array_equal(again, graph_distances(two, [130, 7, 0]))
    assert np.isinf(again[0, :g.n_verts]).all()              # unreachable: as graph_distances, by default
    assert dist.computed == 4
    np.testing.assert_array_equal(dist.components, np.r_[np.zeros(g.n_verts), np.ones(g.n_verts)])
    assert len(dist([])) == 0
    with pytest.raises(IndexError):
        dist([two.n_verts])
    small = GraphDistances(two, max_bytes=2 * 8 * two.n_verts)    # room for two rows
    small([1, 2])
    small([1])                                               # 1 used last: 2 goes first
    small([3])
    small([1, 2])
    assert small.computed == 4 and len(small._rows) == 2


def _ready(worker, seconds: float = 60.0):
    import time

    t = time.perf_counter()
    while not worker.ready and worker.failed is None and time.perf_counter() - t < seconds:
        time.sleep(0.02)
    assert worker.ready, worker.failed
    return worker


def test_a_distance_worker_gives_the_same_rows_bit_for_bit():
    """Rows half computed in the worker process are graph_distances' numbers, in the
    order asked, on several graphs (each sent once, then named by its token, and sent
    again when the worker does not keep it), through the shared buffer or (rows too
    large for it) the pipe; with a closed or a dead worker every row
    is computed here, with the same numbers, and the worker is not used again."""
    from partialmatch.geometry import DistanceWorker, GraphDistances, edge_graph, graph_distances

    s = icosphere(3)
    s = s.with_vertices(s.vertices * (1 + 0.1 * np.sin(5 * s.vertices[:, :1])))
    g = grid(10, size=1.0)
    two = merge(g, g.with_vertices(g.vertices + [3.0, 0, 0]))
    worker = _ready(DistanceWorker(min_rows=4))
    for mesh, w in ((s, worker), (two, worker), (s, worker), (s, _ready(DistanceWorker(min_rows=4, buffer_bytes=64)))):
        dist = GraphDistances(mesh, worker=w)
        src = [5, 0, 5, 130, 7, 99, 1, 64, 3]
        np.testing.assert_array_equal(dist(src, unreachable=9.0), graph_distances(mesh, src, unreachable=9.0))
        assert dist.computed == 8 and w.failed is None
    graph = edge_graph(s)
    worker._tokens[id(graph)], worker._graphs[999] = 999, graph     # a token the worker never got
    np.testing.assert_array_equal(worker.rows(graph, np.arange(20)), graph_distances(s, np.arange(20)))
    assert worker.failed is None
    worker.close()
    assert worker.failed == "closed" and worker._process.poll() is not None
    np.testing.assert_array_equal(worker.rows(graph, np.arange(20)), graph_distances(s, np.arange(20)))

    dead = _ready(DistanceWorker(min_rows=4))
    dead._process.kill()
    dead._process.wait()
    np.testing.assert_array_equal(dead.rows(graph, np.arange(20)), graph_distances(s, np.arange(20)))
    assert dead.failed is not None and not dead.ready


def test_a_distance_worker_that_cannot_start_says_why(monkeypatch):
    """A worker whose interpreter fails to import what it runs, or whose interpreter
    is not Python at all, fails before it is ready (the import error sent back, nothing
    printed), and every row is then computed here."""
    import sys
    import time

    import partialmatch.geometry as geometry

    s = icosphere(2)
    code = geometry._WORKER_CODE.replace("import serve_rows_on", "import no_such_name")
    for patch, why in (((geometry, "_WORKER_CODE", code), "ImportError"), ((sys, "executable", "/bin/false"), "ended")):
        monkeypatch.setattr(*patch)
        broken = geometry.DistanceWorker(min_rows=1)
        monkeypatch.undo()
        t = time.perf_counter()
        while not broken.ready and broken.failed is None and time.perf_counter() - t < 60:
            time.sleep(0.02)
        assert why in broken.failed
        np.testing.assert_array_equal(broken.rows(geometry.edge_graph(s), np.arange(10)),
                                      geometry.graph_distances(s, np.arange(10)))


def test_a_matcher_makes_its_distance_worker_only_with_two_threads():
    from partialmatch.geometry import WorkerSlot

    assert WorkerSlot(False).get(2) is None
    slot = WorkerSlot(True, min_verts=1000)
    assert slot.get(1) is None and slot.get(2, n_verts=999) is None and slot._worker is None
    w = slot.get(2, n_verts=1000)
    assert w is not None and slot.get(4) is w
    w.close()
    assert slot.get(2) is None                              # a closed (failed) worker is not made again


def test_low_pass_keeps_what_lies_in_the_span_and_drops_the_rest(sphere_ops):
    from partialmatch.geometry import low_pass

    phi, mass = sphere_ops.evecs, sphere_ops.mass
    rng = np.random.default_rng(0)
    inside = phi[:, :4] @ rng.normal(size=(4, 3))              # l = 0, 1: the first 4 eigenvectors
    np.testing.assert_allclose(low_pass(inside, phi, mass, 4), inside, atol=1e-6)
    outside = phi[:, 9:12] @ rng.normal(size=(3, 3))           # l = 3
    assert np.abs(low_pass(outside, phi, mass, 4)).max() < 1e-6
    # with weights: the vertices of weight zero take the fit of the others, exactly for the span
    known = rng.random(len(mass)) > 0.5
    np.testing.assert_allclose(low_pass(inside, phi, mass, 4, weights=known), inside, atol=1e-6)
    assert low_pass(inside[:, :1], phi, mass, 4).shape == (len(mass), 1)
