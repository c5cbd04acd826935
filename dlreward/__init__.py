"""dlreward: reward code for reinforcement learning from verified ModelPlex monitors.

    import dlreward
    reward = dlreward.load("models/slc.mx")          # compiled on the fly, cached
    reward.slc_robustness(p, v, vdes, d, e, apost)   # Q(slc), Def. 2

The LongiControl environments are registered with Gymnasium by `import dlreward.envs` (or
`gymnasium.make("dlreward.envs:dlreward/LongiControl-v0")`, Gymnasium's "module:id" form), not
by `import dlreward`: the compiler alone does not load Gymnasium.
"""

import importlib

# name -> the module that defines it: imported on first use (PEP 562), so that importing a
# subpackage (`dlreward.compiler`, `dlreward.envs`) does not load the others
_LAZY = {
    "load": "dlreward.build",
    "compile_source": "dlreward.build",
    "MxError": "dlreward.compiler.errors",
    "COMPILER_VERSION": "dlreward.compiler.version",
    "__version__": "dlreward.compiler.version",
}


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'dlreward' has no attribute {name!r}")
    module = importlib.import_module(_LAZY[name])
    value = getattr(module, "COMPILER_VERSION" if name == "__version__" else name)
    globals()[name] = value
    return value


__all__ = ["load", "compile_source", "MxError", "COMPILER_VERSION"]
