"""Suite-wide settings: every test compiles into a cache of its own run, never the user's.

`dlreward.load` caches generated modules in `$DLREWARD_CACHE` (default `~/.cache/dlreward`).
The suite points it at a temporary folder made for this run (shared by the xdist workers, which
inherit the environment of the process that starts them) and removes it at the end, so a test
run leaves nothing in the user's cache. A `DLREWARD_CACHE` set by the caller is kept. JAX's
persistent compilation cache goes into the same folder."""

from __future__ import annotations

import os
import shutil
import tempfile

_MADE = "DLREWARD_TEST_CACHE_MADE"


def pytest_configure(config):
    if hasattr(config, "workerinput") or os.environ.get("DLREWARD_CACHE"):
        return  # an xdist worker inherits the folder; a caller's own choice stands
    made = os.environ["DLREWARD_CACHE"] = os.environ[_MADE] = tempfile.mkdtemp(
        prefix="dlreward-tests-"
    )
    # the jitted trainer's tests compile the same programs again and again (tiny runs of the
    # same settings): JAX's persistent cache compiles each once per test run
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(made, "jax"))
    # ... every program, not only those over JAX's default of 1 s: a run's evaluation and
    # warm-up scans (about 1 s each, compiled anew by every training session) and the eager
    # operations that initialise its networks (0.1 to 0.6 s each, compiled anew by every
    # process: xdist workers, sweep workers) add up to seconds per test
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")


def pytest_unconfigure(config):
    if hasattr(config, "workerinput"):
        return
    made = os.environ.pop(_MADE, None)
    if made and os.environ.get("DLREWARD_CACHE") == made:
        del os.environ["DLREWARD_CACHE"]
        shutil.rmtree(made, ignore_errors=True)
