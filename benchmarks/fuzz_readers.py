"""Fuzz the mesh readers: mutated copies of real (and synthetic) mesh files must
either read or raise :class:`~partialmatch.errors.MeshError` -- never another
exception, a numpy/scipy warning, or a hang.

Seeds: the smallest ``.off`` files of ``shrec16/cuts``, ``pfarm/shapes`` and
``faust/shapes`` (found
with :func:`partialmatch.datasets.data_root`), each also converted to ASCII PLY,
binary PLY and OBJ with :func:`partialmatch.io.write_mesh`, plus a synthetic
icosphere in the same four formats (so the fuzz never depends on the data).

Mutations: bit flips, truncation, swapped / duplicated / deleted / replaced tokens,
swapped / duplicated / deleted lines, header counts scaled up (up to 10^12).

Usage::

    OMP_NUM_THREADS=1 python benchmarks/fuzz_readers.py --cases 5000 --seed 0 [--json out.json]

prints the count of each outcome (``ok``, ``MeshError``, failures), the most
common MeshError messages (numbers replaced by ``N``) and exits 1 if any case
failed. ``--json`` also writes the counts, the settings and the failures.
"""

from __future__ import annotations

import argparse
import collections
import signal
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

JUNK = [b"nan", b"inf", b"-inf", b"-1", b"0", b"1e300", b"-1e308", b"999999999", b"1000000000000", b"x", b"#",
        b"3", b"4294967296", b"0x10", b"1.5", b"", b"ply", b"OFF", b"f", b"v", b"end_header", b"//", b"1/2/3"]
FAILURES = ("crash", "hang", "warning")


class _Timeout(Exception):
    pass


def seed_files(folder: Path, data_dir=None, n_real: int = 2) -> list[Path]:
    """Write the seed files into ``folder``: a synthetic icosphere and the ``n_real``
    smallest OFF files of each of shrec16/cuts, pfarm/shapes and faust/shapes (if the data is
    there), each as .off, ascii .ply, binary .ply and .obj."""
    import trimesh

    from partialmatch.datasets import data_root
    from partialmatch.io import read_mesh
    from partialmatch.mesh import MeshWarning
    from partialmatch.synthetic import icosphere

    folder.mkdir(parents=True, exist_ok=True)
    meshes = [("synthetic_ico1", icosphere(1))]
    out: list[Path] = []
    root = data_root(data_dir)
    if root is not None:
        for sub in ("shrec16/cuts", "pfarm/shapes", "faust/shapes"):
            d = Path(root) / sub
            if d.is_dir():
                for p in sorted(d.glob("*.off"), key=lambda q: q.stat().st_size)[:n_real]:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", MeshWarning)
                        meshes.append((p.stem, read_mesh(p)))
                    copy = folder / f"{p.stem}_orig.off"  # the file's own bytes too
                    copy.write_bytes(p.read_bytes())
                    out.append(copy)
    for name, m in meshes:
        tm = trimesh.Trimesh(m.vertices, m.faces, process=False)
        for suffix, kw in ((".off", {}), (".obj", {}), ("_ascii.ply", {"encoding": "ascii"}),
                           ("_binary.ply", {"encoding": "binary"})):
            p = folder / f"{name}{suffix}"
            tm.export(str(p), file_type=p.suffix[1:], **kw)
            out.append(p)
    return out


def _tokens(data: bytes) -> list[tuple[int, int]]:
    """``(start, end)`` byte spans of whitespace-separated tokens."""
    import re

    return [(m.start(), m.end()) for m in re.finditer(rb"\S+", data)]


def mutate(data: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    """One random mutation of ``data``: ``(kind, mutated bytes)``."""
    kind = rng.choice(["bitflip", "truncate", "token_swap", "token_dup", "token_del", "token_junk",
                       "line_swap", "line_dup", "line_del", "header_count", "chunk"])
    b = bytearray(data)
    if kind == "bitflip":
        for _ in range(int(rng.integers(1, 9))):
            i = int(rng.integers(len(b)))
            b[i] ^= 1 << int(rng.integers(8))
        return kind, bytes(b)
    if kind == "truncate":
        return kind, bytes(b[:int(rng.integers(0, len(b)))])
    if kind == "chunk":  # overwrite a run of bytes with random ones
        i = int(rng.integers(len(b)))
        n = int(rng.integers(1, 64))
        b[i:i + n] = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        return kind, bytes(b)
    if kind.startswith("line"):
        lines = data.split(b"\n")
        i, j = (int(x) for x in rng.integers(0, len(lines), 2))
        if kind == "line_swap":
            lines[i], lines[j] = lines[j], lines[i]
        elif kind == "line_dup":
            lines.insert(j, lines[i])
        else:
            del lines[i]
        return kind, b"\n".join(lines)
    toks = _tokens(data)
    if not toks:
        return kind, data
    if kind == "header_count":  # scale an early integer token (a header count) up
        early = [t for t in toks[:40] if data[t[0]:t[1]].isdigit()] or toks[:1]
        s, e = early[int(rng.integers(len(early)))]
        new = str(int(rng.choice([2, 10, 1000, 10 ** 6, 10 ** 12])) * max(int(data[s:e]) if data[s:e].isdigit()
                                                                             else 1, 1)).encode()
        return kind, data[:s] + new + data[e:]
    i = int(rng.integers(len(toks)))
    s, e = toks[i]
    if kind == "token_swap":
        s2, e2 = toks[int(rng.integers(len(toks)))]
        if s2 < s:
            s, e, s2, e2 = s2, e2, s, e
        if s2 < e:
            return kind, data
        return kind, data[:s] + data[s2:e2] + data[e:s2] + data[s:e] + data[e2:]
    if kind == "token_dup":
        return kind, data[:e] + b" " + data[s:e] + data[e:]
    if kind == "token_del":
        return kind, data[:s] + data[e:]
    return kind, data[:s] + JUNK[int(rng.integers(len(JUNK)))] + data[e:]


def read_one(path: Path, time_limit: float = 10.0) -> str:
    """Read ``path``; the outcome: ``ok``, ``MeshError:<problem>``, ``crash:<type>``,
    ``warning:<category>`` or ``hang`` (over ``time_limit`` seconds)."""
    from partialmatch.errors import MeshError
    from partialmatch.io import read_mesh
    from partialmatch.mesh import MeshWarning

    def on_alarm(signum, frame):
        raise _Timeout()

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, time_limit)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with np.errstate(all="warn"):
                read_mesh(path)
        bad = [w for w in caught if not issubclass(w.category, MeshWarning)]
        if bad:
            return f"warning:{bad[0].category.__name__}:{str(bad[0].message)[:80]}"
        return "ok"
    except MeshError as exc:
        if "\n" in str(exc) or str(path) not in str(exc):
            return f"crash:bad-message:{str(exc)[:80]}"
        return f"MeshError:{exc.problem}"
    except _Timeout:
        return "hang"
    except Exception as exc:  # noqa: BLE001 - any other exception is what we hunt for
        return f"crash:{type(exc).__name__}:{str(exc)[:80]}"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def message_kind(problem: str) -> str:
    """A MeshError problem with numbers and quoted tokens blanked, to count kinds of message."""
    import re

    return re.sub(r"-?\d+(\.\d+)?(e[+-]?\d+)?", "N", re.sub(r"'[^']*'|\"[^\"]*\"", "'…'", problem))


def run_fuzz(seeds: list[Path], n_cases: int, seed: int, workdir: Path, time_limit: float = 10.0,
             progress: bool = False, messages: collections.Counter | None = None,
             mutations: collections.Counter | None = None) -> tuple[collections.Counter, list[tuple[str, str, str]]]:
    """``n_cases`` mutated copies of the ``seeds`` (round robin) read back.

    Returns the outcome counts (``ok``, ``MeshError``, ``crash``, ``hang``,
    ``warning``) and the failures as ``(seed file, mutation, outcome)``; failing
    inputs are kept in ``workdir/failures``. ``messages``, if given, counts the
    MeshError messages by :func:`message_kind`; ``mutations``, if given, counts
    ``(first mutation, outcome)``.
    """
    rng = np.random.default_rng(seed)
    originals = [(p, p.read_bytes()) for p in seeds]
    counts: collections.Counter = collections.Counter()
    failures = []
    fail_dir = workdir / "failures"
    it = range(n_cases)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc="fuzz", unit="case", file=sys.stderr)
    for c in it:
        src, data = originals[c % len(originals)]
        kind, mutated = mutate(data, rng)
        if rng.random() < 0.3:  # sometimes stack a second mutation
            kind2, mutated = mutate(mutated, rng)
            kind = f"{kind}+{kind2}"
        case = workdir / f"case{src.suffix}"
        case.write_bytes(mutated)
        outcome = read_one(case, time_limit)
        key, _, detail = outcome.partition(":")
        counts[key] += 1
        if key == "MeshError" and messages is not None:
            messages[message_kind(detail)] += 1
        if mutations is not None:
            mutations[(kind.split("+")[0], key)] += 1
        if key in FAILURES:
            fail_dir.mkdir(exist_ok=True)
            (fail_dir / f"{c:06d}_{src.name}").write_bytes(mutated)
            failures.append((src.name, kind, outcome))
    return counts, failures


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=5000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--data-dir", default=None)
    p.add_argument("--n-real", type=int, default=2, help="smallest real files per data folder (default 2)")
    p.add_argument("--time-limit", type=float, default=10.0, help="seconds per case before it counts as a hang")
    p.add_argument("--workdir", default=None, help="keep seeds and failing inputs here (default: a temp dir)")
    p.add_argument("--json", default=None, help="also write settings, counts and failures here")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    messages: collections.Counter = collections.Counter()
    mutations: collections.Counter = collections.Counter()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.workdir or tmp)
        work.mkdir(parents=True, exist_ok=True)
        seeds = seed_files(work / "seeds", args.data_dir, args.n_real)
        sizes = {s.name: s.stat().st_size for s in seeds}
        t, cpu = time.perf_counter(), time.process_time()
        counts, failures = run_fuzz(seeds, args.cases, args.seed, work, args.time_limit, progress=not args.quiet,
                                    messages=messages, mutations=mutations)
        wall, cpu = time.perf_counter() - t, time.process_time() - cpu
    print(f"seed files: {len(seeds)} ({', '.join(s.name for s in seeds)})")
    print(f"cases: {args.cases}, seed {args.seed}, {wall:.1f} s wall, {cpu:.1f} s CPU")
    for k, v in counts.most_common():
        print(f"  {k:<12} {v}")
    print(f"MeshError messages: {len(messages)} kinds; most common:")
    for k, v in messages.most_common(15):
        print(f"  {v:>6}  {k[:110]}")
    n_fail = sum(v for k, v in counts.items() if k in FAILURES)
    print(f"failures: {n_fail}")
    for f in failures[:30]:
        print("  ", *f)
    if args.json:
        import json

        by_mut: dict[str, dict[str, int]] = {}
        for (m, k), v in sorted(mutations.items()):
            by_mut.setdefault(m, {})[k] = v
        out = {"command": "python benchmarks/fuzz_readers.py " + " ".join(argv if argv is not None else sys.argv[1:]),
               "cases": args.cases, "seed": args.seed, "time_limit_s": args.time_limit, "n_real": args.n_real,
               "seed_files": sizes, "wall_s": round(wall, 1), "cpu_s": round(cpu, 1),
               "counts": dict(counts), "failures": n_fail,
               "failure_cases": [list(f) for f in failures[:100]], "by_mutation": by_mut,
               "mesh_error_kinds": len(messages), "mesh_error_messages": dict(messages.most_common(40))}
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1, ensure_ascii=False))
        print(f"wrote {args.json}")
    return 1 if n_fail else 0


if __name__ == "__main__":
    sys.exit(main())
