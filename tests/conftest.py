"""Suite-wide settings: every test compiles into a cache of its own run, never the user's.

`dlreward.load` caches generated modules in `$DLREWARD_CACHE` (default `~/.cache/dlreward`).
The suite points it at a temporary folder made for this run (shared by the xdist workers, which
inherit the environment of the process that starts them) and removes it at the end, so a test
run leaves nothing in the user's cache. A `DLREWARD_CACHE` set by the caller is kept."""

from __future__ import annotations

import os
import shutil
import tempfile

_MADE = "DLREWARD_TEST_CACHE_MADE"


def pytest_configure(config):
    if hasattr(config, "workerinput") or os.environ.get("DLREWARD_CACHE"):
        return  # an xdist worker inherits the folder; a caller's own choice stands
    os.environ["DLREWARD_CACHE"] = os.environ[_MADE] = tempfile.mkdtemp(prefix="dlreward-tests-")


def pytest_unconfigure(config):
    if hasattr(config, "workerinput"):
        return
    made = os.environ.pop(_MADE, None)
    if made and os.environ.get("DLREWARD_CACHE") == made:
        del os.environ["DLREWARD_CACHE"]
        shutil.rmtree(made, ignore_errors=True)
