"""The formula compiler: `.mx` text -> numba reward module, one pass per module:

    parse -> resolve -> normalise -> quantitative (Q) -> scaling -> rewards -> emit

`compile_text` (in `driver`) runs the passes up to a `Compiled` result; `emit.module_source` and
`signtest.test_source` turn that into Python source. Every pass takes and returns immutable trees.
`version` holds `COMPILER_VERSION`, which every generated file records.
"""

from __future__ import annotations

from .driver import Compiled, CompiledMonitor, compile_file, compile_text, read_source
from .rewards import RewardFunction, SafetyReward
from .version import COMPILER_VERSION

__all__ = ["COMPILER_VERSION", "Compiled", "CompiledMonitor", "SafetyReward",
           "RewardFunction", "compile_text", "compile_file", "read_source"]
