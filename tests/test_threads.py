"""partialmatch.threads: the spin limits are set before the numeric libraries load, and
only then; a variable the user set is kept."""

import subprocess
import sys

from partialmatch.threads import READERS, SHORT_WAITS, short_thread_waits


def test_it_sets_the_missing_variables_before_the_libraries_load():
    env = {"OPENBLAS_THREAD_TIMEOUT": "28"}
    added = short_thread_waits(env, loaded={"json": object()})
    assert env["OPENBLAS_THREAD_TIMEOUT"] == "28"            # the user's value stays
    assert added == {k: v for k, v in SHORT_WAITS.items() if k != "OPENBLAS_THREAD_TIMEOUT"}
    assert all(env[k] == v for k, v in added.items())


def test_it_does_nothing_once_a_library_has_loaded():
    for name in READERS:
        env: dict[str, str] = {}
        assert short_thread_waits(env, loaded={name: object()}) == {}
        assert env == {}


def _run(code: str) -> str:
    env = {"PATH": "/usr/bin:/bin"}          # none of the variables set
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          check=True).stdout.strip()


def test_the_command_sets_them_before_numpy_loads():
    # importing the command's module loads none of the libraries, so main() is in time
    code = ("import os, sys\n"
            "import partialmatch.cli as cli\n"
            "before = [m for m in ('numpy', 'scipy', 'torch') if m in sys.modules]\n"
            "cli.main([])\n"                    # no sub-command: prints the help, returns 2
            "print(before, os.environ.get('OPENBLAS_THREAD_TIMEOUT'), os.environ.get('GOMP_SPINCOUNT'))")
    assert _run(code).splitlines()[-1] == f"[] {SHORT_WAITS['OPENBLAS_THREAD_TIMEOUT']} {SHORT_WAITS['GOMP_SPINCOUNT']}"


def test_the_package_still_gives_mesh():
    assert _run("import partialmatch, sys; print('Mesh' in dir(partialmatch), partialmatch.Mesh.__name__, "
                "'numpy' in sys.modules)") == "True Mesh True"
