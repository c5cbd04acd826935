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


def test_the_shield_and_the_cost_need_no_experiment_harness():
    # Shield and MonitorCost bind a monitor to a user's environment: the library's bindings
    # (dlreward.binding, dlreward.mapping), not the harness of the paper's experiment.
    loaded = loaded_after("import dlreward.safety")
    assert not [m for m in loaded if m.startswith("dlreward.experiments")], loaded
    assert not [m for m in loaded if m.split(".")[0] in ("stable_baselines3", "torch", "jax")]


def private_imports() -> list:
    """(module, line, name) for every `from <dlreward module> import _name` in the package: a
    private name used across modules is an interface nobody declared."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "dlreward"
    found = []
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if not isinstance(node, ast.ImportFrom):
                continue
            ours = node.level > 0 or (node.module or "").split(".")[0] == "dlreward"
            for alias in node.names if ours else ():
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    found.append((str(path.relative_to(root.parent)), node.lineno, alias.name))
    return found


def test_no_module_imports_a_private_name_of_another():
    assert private_imports() == []
