"""A long compile says what it is doing (`dlreward compile` on stderr), a quick one says nothing."""

from __future__ import annotations

import logging
import time

from dlreward.cli import _ProgressOnStderr


def test_a_stage_that_takes_long_is_shown_with_its_seconds(capsys):
    with _ProgressOnStderr("dlreward", after=0.0, every=0.0):
        logging.getLogger("dlreward.build").info("compiling %s", "wide.mx")
        time.sleep(1.2)  # the watcher looks every 0.5 s
    lines = capsys.readouterr().err.splitlines()
    assert lines and lines[0].startswith("compiling wide.mx (")
    assert lines[0].endswith(" s)")


def test_a_quick_compile_prints_nothing_and_leaves_the_logger_as_it_was(capsys):
    logger = logging.getLogger("dlreward")
    level = logger.level
    with _ProgressOnStderr("dlreward", after=60.0):
        logging.getLogger("dlreward.compiler.checks.solver").info("sign test of m: z3 query 1 of 2")
    assert capsys.readouterr().err == ""
    assert logger.level == level and not logger.handlers
