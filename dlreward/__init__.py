"""dlreward: reward code for reinforcement learning from verified ModelPlex monitors.

    import dlreward
    reward = dlreward.load("models/slc.mx")          # compiled on the fly, cached
    reward.slc_robustness(p, v, vdes, d, e, apost)   # Q(slc), Def. 2

Importing the package also registers the LongiControl environments with Gymnasium
(`gymnasium.make("dlreward/LongiControl-v0")`).
"""

from .build import compile_source, load
from .compiler import COMPILER_VERSION
from .compiler.errors import MxError

__version__ = COMPILER_VERSION


from .envs import register_envs  # noqa: E402  (registration only: no physics is compiled)

register_envs()

__all__ = ["load", "compile_source", "MxError", "COMPILER_VERSION"]
