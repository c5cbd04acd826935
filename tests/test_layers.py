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
    """(module, line, name) for every `from <dlreward module> import _name` in the package, and
    every `name._private` where `name` is something imported from the package (a module, a
    class): a private name used across modules is an interface nobody declared."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "dlreward"
    found = []
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        where = str(path.relative_to(root.parent))
        imported = set()  # the names bound to something of the package
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                imported |= {(a.asname or a.name).split(".")[0] for a in node.names
                             if a.name.split(".")[0] == "dlreward"}
            if not isinstance(node, ast.ImportFrom):
                continue
            ours = node.level > 0 or (node.module or "").split(".")[0] == "dlreward"
            for alias in node.names if ours else ():
                imported.add(alias.asname or alias.name)
                if private(alias.name):
                    found.append((where, node.lineno, alias.name))
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and private(node.attr):
                owner = node.value  # `kyx.oracle._run`: the name the chain starts from
                while isinstance(owner, ast.Attribute):
                    owner = owner.value
                if isinstance(owner, ast.Name) and owner.id in imported:
                    found.append((where, node.lineno, ast.unparse(node)))
    return found


def private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def test_no_module_imports_a_private_name_of_another():
    assert private_imports() == []


def sources() -> list:
    """(path relative to the repository, syntax tree) of every module of the package."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    return [(path.relative_to(root).as_posix(), ast.parse(path.read_text(encoding="utf-8")))
            for path in sorted((root / "dlreward").rglob("*.py"))]


def imported_modules(path: str, node) -> list:
    """The absolute names of the modules an import statement in the file `path` names (for
    `from m import a`, `m` and `m.a`: `a` may be a submodule)."""
    import ast

    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    package = path[:-3].replace("/", ".")
    package = package.rsplit(".", 1)[0] if not package.endswith("__init__") else package[:-9]
    base = node.module or ""
    if node.level:
        anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
        base = ".".join(anchor + ([node.module] if node.module else []))
    return [base] + [f"{base}.{alias.name}" for alias in node.names]


def test_the_compiler_imports_nothing_of_the_package_outside_itself():
    # what a fresh interpreter loads (above) misses an import inside a function, which runs
    # later: the driver's and the resolver's of dlreward.kyx, the sign test's of kyx.oracle
    import ast

    found = []
    for path, tree in sources():
        if not path.startswith("dlreward/compiler/"):
            continue
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                outside = [m for m in imported_modules(path, node)
                           if m.split(".")[0] == "dlreward" and m != "dlreward"
                           and not m.startswith("dlreward.compiler")]
                found += [(path, node.lineno, m) for m in outside[:1]]
    assert found == []


def test_compiling_an_mx_file_and_its_sign_test_loads_no_front_end_or_harness():
    code = ("from dlreward.compiler import compile_text\n"
            "from dlreward.compiler.emit import module_source\n"
            "from dlreward.compiler.signtest import test_source\n"
            "compiled = compile_text('state x;\\nmonitor m = x > 0;\\n', 'm.mx')\n"
            "module_source(compiled)\n"
            "test_source(compiled, 'm_reward.py', 'test_m_reward.py')\n"
            "import sys\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'gymnasium'\n"
            "             or m.startswith(('dlreward.kyx', 'dlreward.experiments'))))\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == "[]"


def test_a_front_end_is_registered_by_importing_it_not_by_the_compiler():
    code = ("from dlreward.compiler import compile_text, frontends\n"
            "from dlreward.compiler.errors import MxError\n"
            "text = open('models/acc.kyx').read()\n"
            "try:\n"
            "    compile_text(text, 'acc.kyx')\n"
            "except MxError as error:\n"
            "    print(error.__notes__)\n"
            "import dlreward.kyx\n"
            "print(sorted(frontends.REGISTERED), list(compile_text(text, 'acc.kyx').controllers))\n")
    from pathlib import Path

    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True, cwd=Path(__file__).resolve().parents[1])
    alone, registered = result.stdout.splitlines()
    assert "acc.kyx was read as .mx: no front end for .kyx files is registered" in alone
    assert registered == "['.key', '.kyx'] ['ctrl']"


# What a function may import when it runs rather than at the top of its module: a heavy
# library (llvmlite's native one too; and obligations, which imports sympy), a command of the
# command line (so that `dlreward --help` stays fast) and the experiment harness's torch, jax
# and plots. Any other import inside a function hides a cycle between modules, or nothing.
DEFERRED = ("z3", "sympy", "mpmath", "numpy", "llvmlite", "dlreward.compiler.obligations")
DEFERRING_FILES = ("dlreward/cli.py", "dlreward/experiments/")
def function_local_imports() -> list:
    """(file, line, module) of every import inside a function that is not a deferral above."""
    import ast

    found = []
    for path, tree in sources():
        if path.startswith(DEFERRING_FILES):
            continue
        for function in ast.walk(tree):
            if not isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(function):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    module = imported_modules(path, node)[0]
                    if module.split(".")[0] not in DEFERRED and module not in DEFERRED:
                        found.append((path, node.lineno, module))
    return found


def test_no_import_inside_a_function_but_to_defer_a_heavy_library():
    assert function_local_imports() == []


def module_name(path: str) -> str:
    name = path[:-3].replace("/", ".")
    return name[:-len(".__init__")] if name.endswith(".__init__") else name


def import_graph() -> tuple:
    """The package's imports as two maps, module -> the package modules it imports at its top
    (when it is imported) and module -> [(line, module)] of those it imports inside a function.
    An import of a module's own enclosing package is left out: Python has run that package's
    `__init__` before the module, whatever the module imports."""
    import ast

    trees = dict(sources())
    known = {module_name(path) for path in trees}
    top, inside = {}, {}
    for path, tree in trees.items():
        name = module_name(path)
        ancestors = {name.rsplit(".", k)[0] for k in range(1, name.count(".") + 1)}
        in_functions = {id(node) for function in ast.walk(tree)
                        if isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef))
                        for node in ast.walk(function)}
        top[name], inside[name] = set(), []
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            targets = {m for m in imported_modules(path, node) if m in known} - ancestors
            if id(node) in in_functions:
                inside[name] += [(node.lineno, m) for m in sorted(targets)]
            else:
                top[name] |= targets
    return top, inside


def reached_from(module: str, top: dict) -> set:
    """Every module that importing `module` imports, through the top-level imports."""
    seen, stack = set(), [module]
    while stack:
        for imported in top.get(stack.pop(), ()):
            if imported not in seen:
                seen.add(imported)
                stack.append(imported)
    return seen


def test_no_import_inside_a_function_stands_in_for_a_cycle():
    # The files DEFERRING_FILES exempts above may defer their imports (for a fast command line,
    # for the harness's optional libraries), but not to hide a cycle: a module imported inside a
    # function must not import, at its top, the module that imports it.
    top, inside = import_graph()
    cycles = [(module, line, imported) for module, imports in sorted(inside.items())
              for line, imported in imports if module in reached_from(imported, top)]
    assert cycles == []


def test_the_cycle_check_sees_a_cycle():
    top = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}
    assert "a" in reached_from("b", top) and "d" not in reached_from("a", top)
