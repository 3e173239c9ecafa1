"""A short fuzz of the mesh readers (the long one: benchmarks/fuzz_readers.py).

Mutated copies of mesh files must read or raise MeshError (one line, naming the
file): no other exception, no numpy/scipy warning, no hang (a per-case time limit).
"""

from __future__ import annotations

import numpy as np

from scripts import load_benchmark

fuzz = load_benchmark("fuzz_readers")


def _no_failures(counts, failures):
    assert not failures, failures[:10]
    assert sum(v for k, v in counts.items() if k in fuzz.FAILURES) == 0, counts


def test_fuzz_synthetic_files(tmp_path):
    """Never skips: seeds are a synthetic icosphere as .off, .obj, ascii and binary .ply."""
    seeds = [p for p in fuzz.seed_files(tmp_path / "seeds", n_real=0) if p.name.startswith("synthetic")]
    assert {p.suffix for p in seeds} == {".off", ".obj", ".ply"}
    counts, failures = fuzz.run_fuzz(seeds, n_cases=200, seed=1, workdir=tmp_path, time_limit=10.0)
    _no_failures(counts, failures)
    assert counts["MeshError"] > 0 and counts["ok"] > 0  # the mutations do reach both outcomes


def test_fuzz_real_files(data_root, tmp_path):
    seeds = [p for p in fuzz.seed_files(tmp_path / "seeds", data_dir=data_root, n_real=1)
             if not p.name.startswith("synthetic")]
    assert seeds
    counts, failures = fuzz.run_fuzz(seeds, n_cases=200, seed=2, workdir=tmp_path, time_limit=10.0)
    _no_failures(counts, failures)


def test_mutations_are_deterministic():
    data = b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
    a = [fuzz.mutate(data, np.random.default_rng(7)) for _ in range(3)]
    b = [fuzz.mutate(data, np.random.default_rng(7)) for _ in range(3)]
    assert a == b


def test_fuzz_harness_flags_crashes_and_hangs(tmp_path, monkeypatch):
    """The harness itself: a reader that raises something else, warns or hangs is a failure."""
    import time
    import warnings

    import partialmatch.io as io

    p = tmp_path / "x.off"
    p.write_text("OFF\n")
    for behaviour, expected in ((lambda path: 1 / 0, "crash"), (lambda path: warnings.warn("w", RuntimeWarning), "warning"),
                                (lambda path: time.sleep(5), "hang")):
        monkeypatch.setattr(io, "read_mesh", behaviour)
        assert fuzz.read_one(p, time_limit=0.5).split(":")[0] == expected
