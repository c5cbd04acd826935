"""The formula compiler: `.mx` text -> a reward module, one pass per module, in layers that
each import only the ones above them:

    language/  ast, traversal, functions, terms, parse, resolve, show (readable math)
    passes/    normalise -> quantitative (Q) -> scaling -> rewards; obligations (Def. 4)
    backends/  the module model, and one folder per target: numba/ (llvm/ for large
               monitors), jax/, torch/; registered by name (`backends.back_end`)
    checks/    the exact reference, the solver's states, the generated sign test

`compile_text` (in `driver`) runs the language and the passes up to a `Compiled` result; a back
end's `module_source` (`backends.back_end(name)`) and `checks.signtest.test_source` turn that
into Python source. Every pass takes and returns immutable trees. `version` holds
`COMPILER_VERSION`, which every generated file records; `errors` the user errors and
`CompilerBug`; `frontends` the registry of other kinds of source file; `reward_kinds` the
registry of reward kinds (Def. 3, Example 5: each defined once, read by every layer);
`rendering` the templates' environment.
"""

from __future__ import annotations

from .driver import Compiled, CompiledMonitor, compile_file, compile_text, read_source
from .passes.rewards import RewardFunction, SafetyReward
from .version import COMPILER_VERSION

__all__ = [
    "COMPILER_VERSION",
    "Compiled",
    "CompiledMonitor",
    "SafetyReward",
    "RewardFunction",
    "compile_text",
    "compile_file",
    "read_source",
]
