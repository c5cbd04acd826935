"""The layers of the package (issue 18): the compiler core loads none of its front ends, the
experiment harness or Gymnasium; the package root loads nothing until a name is used."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

FORBIDDEN = ("gymnasium", "dlreward.kyx", "dlreward.experiments", "dlreward.envs", "numba",
             "jax", "torch", "stable_baselines3", "z3", "sympy")


def loaded_after(statement: str) -> list:
    """The FORBIDDEN modules (and their submodules) a fresh interpreter has after `statement`."""
    code = (f"{statement}\nimport json, sys\n"
            f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in "
            f"{sorted({f.split('.')[0] for f in FORBIDDEN})!r} and any(m == f or "
            f"m.startswith(f + '.') for f in {list(FORBIDDEN)!r}))))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    return json.loads(result.stdout)


@pytest.mark.parametrize("statement", ["import dlreward", "import dlreward.compiler",
                                       "from dlreward.compiler import compile_text"])
def test_the_compiler_loads_no_front_end_harness_or_gymnasium(statement):
    assert loaded_after(statement) == []


def test_the_environments_register_on_their_own_import():
    assert "gymnasium" in loaded_after("import dlreward.envs")
    code = ("import gymnasium as gym\n"
            "env = gym.make('dlreward.envs:dlreward/LongiControl-v0')\n"
            "print(env.spec.id)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "dlreward/LongiControl-v0"
