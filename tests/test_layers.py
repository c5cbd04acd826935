"""The layers of the package (issue 18): the compiler core loads none of its front ends, the
experiment harness or Gymnasium; the package root loads nothing until a name is used."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

FORBIDDEN = (
    "gymnasium",
    "dlreward.kyx",
    "dlreward.experiments",
    "dlreward.envs",
    "numba",
    "jax",
    "torch",
    "stable_baselines3",
    "z3",
    "sympy",
)


def loaded_after(statement: str) -> list:
    """The FORBIDDEN modules (and their submodules) a fresh interpreter has after `statement`."""
    code = (
        f"{statement}\nimport json, sys\n"
        f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in "
        f"{sorted({f.split('.')[0] for f in FORBIDDEN})!r} and any(m == f or "
        f"m.startswith(f + '.') for f in {list(FORBIDDEN)!r}))))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    return json.loads(result.stdout)


@pytest.mark.parametrize(
    "statement",
    ["import dlreward", "import dlreward.compiler", "from dlreward.compiler import compile_text"],
)
def test_the_compiler_loads_no_front_end_harness_or_gymnasium(statement):
    assert loaded_after(statement) == []


def test_the_environments_register_on_their_own_import():
    assert "gymnasium" in loaded_after("import dlreward.envs")
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('dlreward.envs:dlreward/LongiControl-v0')\n"
        "print(env.spec.id)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "dlreward/LongiControl-v0"


def test_the_shield_and_the_cost_need_no_experiment_harness():
    # Shield and MonitorCost bind a monitor to a user's environment: the library's bindings
    # (dlreward.binding, dlreward.mappings), not the harness of the paper's experiment.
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
                imported |= {
                    (a.asname or a.name).split(".")[0]
                    for a in node.names
                    if a.name.split(".")[0] == "dlreward"
                }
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
    return [
        (path.relative_to(root).as_posix(), ast.parse(path.read_text(encoding="utf-8")))
        for path in sorted((root / "dlreward").rglob("*.py"))
    ]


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
        anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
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
                outside = [
                    m
                    for m in imported_modules(path, node)
                    if m.split(".")[0] == "dlreward"
                    and m != "dlreward"
                    and not m.startswith("dlreward.compiler")
                ]
                found += [(path, node.lineno, m) for m in outside[:1]]
    assert found == []


def test_compiling_an_mx_file_and_its_sign_test_loads_no_front_end_or_harness():
    code = (
        "from dlreward.compiler import compile_text\n"
        "from dlreward.compiler.backends.numba import module_source\n"
        "from dlreward.compiler.checks.signtest import test_source\n"
        "compiled = compile_text('state x;\\nmonitor m = x > 0;\\n', 'm.mx')\n"
        "module_source(compiled)\n"
        "test_source(compiled, 'm_reward.py', 'test_m_reward.py')\n"
        "import sys\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'gymnasium'\n"
        "             or m.startswith(('dlreward.kyx', 'dlreward.experiments'))))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == "[]"


def test_a_front_end_is_registered_by_importing_it_not_by_the_compiler():
    code = (
        "from dlreward.compiler import compile_text, frontends\n"
        "from dlreward.compiler.errors import MxError\n"
        "text = open('models/acc.kyx').read()\n"
        "try:\n"
        "    compile_text(text, 'acc.kyx')\n"
        "except MxError as error:\n"
        "    print(error.__notes__)\n"
        "import dlreward.kyx\n"
        "print(sorted(frontends.REGISTERED), list(compile_text(text, 'acc.kyx').controllers))\n"
    )
    from pathlib import Path

    result = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=Path(__file__).resolve().parents[1],
    )
    alone, registered = result.stdout.splitlines()
    assert "acc.kyx was read as .mx: no front end for .kyx files is registered" in alone
    assert registered == "['.key', '.kyx'] ['ctrl']"


def module_name(path: str) -> str:
    name = path[:-3].replace("/", ".")
    return name[: -len(".__init__")] if name.endswith(".__init__") else name


def third_party(module: str) -> bool:
    root = module.split(".")[0]
    return root not in ("dlreward", "__future__") and root not in sys.stdlib_module_names


def import_graph() -> tuple:
    """The package's imports, three maps: module -> the package modules it imports at its top
    (when it is imported), module -> the third-party libraries it imports there, and module ->
    [(line, package modules, third-party libraries)] of each import inside a function. A
    module's own enclosing packages are left out of the first: Python runs their `__init__`
    before the module, whatever the module imports. An import under `if TYPE_CHECKING:` is
    left out of all three: it never runs (the type checker alone reads it)."""
    import ast

    trees = dict(sources())
    known = {module_name(path) for path in trees}
    top: dict[str, set] = {}
    libraries: dict[str, set] = {}
    inside: dict[str, list] = {}
    for path, tree in trees.items():
        name = module_name(path)
        ancestors = {name.rsplit(".", k)[0] for k in range(1, name.count(".") + 1)}
        in_functions = {
            id(node)
            for function in ast.walk(tree)
            if isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef))
            for node in ast.walk(function)
        }
        never_run = type_checking_only(tree)
        top[name], libraries[name], inside[name] = set(), set(), []
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)) or id(node) in never_run:
                continue
            named = imported_modules(path, node)
            ours = {m for m in named if m in known}
            theirs = {
                m.split(".")[0]
                for m in named[: 1 if isinstance(node, ast.ImportFrom) else None]
                if third_party(m)
            }
            if id(node) in in_functions:
                inside[name].append((node.lineno, ours, theirs))
            else:
                top[name] |= ours - ancestors
                libraries[name] |= theirs
    return top, libraries, inside


def type_checking_only(tree) -> set:
    """The ids of the nodes under an `if TYPE_CHECKING:` (or `typing.TYPE_CHECKING`)."""
    import ast

    def flag(test) -> bool:
        return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
            isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
        )

    return {
        id(node)
        for block in ast.walk(tree)
        if isinstance(block, ast.If) and flag(block.test)
        for statement in block.body
        for node in ast.walk(statement)
    }


def test_an_import_for_the_type_checker_only_is_no_run_time_import():
    import ast

    tree = ast.parse(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import sympy\nelse:\n"
        "    import z3\nimport numpy\n"
    )
    skipped = type_checking_only(tree)
    imports = [n for n in ast.walk(tree) if isinstance(n, ast.Import)]
    assert [n.names[0].name for n in imports if id(n) in skipped] == ["sympy"]


def reached_from(module: str, top: dict) -> set:
    """Every module that importing `module` imports, through the top-level imports."""
    seen, stack = set(), [module]
    while stack:
        for imported in top.get(stack.pop(), ()):
            if imported not in seen:
                seen.add(imported)
                stack.append(imported)
    return seen


def test_no_import_inside_a_function_but_to_defer_a_library():
    # An import inside a function is there to put off loading a third-party library (sympy,
    # z3, torch, jax, stable-baselines3; jinja2 and numba for `dlreward --help`) until a call
    # needs it. One whose module loads, through its own top-level imports, no library that the
    # importing module has not loaded already defers nothing: it belongs at the top.
    top, libraries, inside = import_graph()
    on_demand = {"dlreward.kyx"}  # a front end registers itself on import: the command line
    # imports it when a .kyx or .key file is named, as a plugin is loaded

    def loaded(modules: set) -> set:
        reached = set(modules).union(*(reached_from(m, top) for m in modules))
        return set().union(*(libraries[m] for m in reached))

    idle = [
        (module, line)
        for module, imports in sorted(inside.items())
        for line, ours, theirs in imports
        if not (theirs | loaded(ours)) - loaded({module}) and not ours & on_demand
    ]
    assert idle == []


def test_no_import_inside_a_function_stands_in_for_a_cycle():
    # A module imported inside a function must not import, at its top, the module that imports
    # it: the deferral above would then also be what keeps the two modules from a cycle.
    top, _, inside = import_graph()
    cycles = [
        (module, line, imported)
        for module, imports in sorted(inside.items())
        for line, ours, _ in imports
        for imported in sorted(ours)
        if not module.startswith(imported + ".") and module in reached_from(imported, top)
    ]
    assert cycles == []


def test_the_import_graph_sees_a_cycle_and_a_library():
    top = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}
    assert "a" in reached_from("b", top) and "d" not in reached_from("a", top)
    assert third_party("sympy.core") and not third_party("json") and not third_party("dlreward")


# --------------------------------------------------------------------- the "never" rules
# The design's rules over the package's import graph: every import, at the top of a module or
# inside a function, and every module a string names (what `importlib.import_module` loads:
# the back ends' table, the root's lazy names) counts.
FACE = ("dlreward.build", "dlreward.cli", "dlreward.tools")
NEVER = [
    ("a front end never imports the face", ("dlreward.kyx",), FACE),
    (
        "the language never imports a pass, a check or a back end",
        ("dlreward.compiler.language",),
        ("dlreward.compiler.passes", "dlreward.compiler.checks", "dlreward.compiler.backends"),
    ),
    (
        "a pass never imports emit or a check",
        ("dlreward.compiler.passes",),
        ("dlreward.compiler.backends", "dlreward.compiler.checks"),
    ),
    ("emit never imports a check", ("dlreward.compiler.backends",), ("dlreward.compiler.checks",)),
    (
        "the compiler never imports the package outside it",
        ("dlreward.compiler",),
        (
            "dlreward.kyx",
            "dlreward.experiments",
            "dlreward.envs",
            "dlreward.build",
            "dlreward.cli",
            "dlreward.tools",
            "dlreward.safety",
            "dlreward.binding",
        ),
    ),
    ("the environments never import the experiment", ("dlreward.envs",), ("dlreward.experiments",)),
    (
        "the library never imports the developer tools",
        (
            "dlreward.compiler",
            "dlreward.kyx",
            "dlreward.envs",
            "dlreward.experiments",
            "dlreward.build",
            "dlreward.safety",
            "dlreward.binding",
            "dlreward.mappings",
        ),
        ("dlreward.tools",),
    ),
]


def every_import() -> dict:
    """module -> {(line, module it imports)}: import statements anywhere in the module, and
    string constants that name a module of the package (an `importlib` load's target)."""
    import ast

    trees = dict(sources())
    known = {module_name(path) for path in trees}
    found = {}
    for path, tree in trees.items():
        name = module_name(path)
        edges = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                edges |= {(node.lineno, m) for m in imported_modules(path, node) if m in known}
            elif (
                isinstance(node, ast.Constant)
                and isinstance(node.value, str)
                and node.value in known
            ):
                edges.add((node.lineno, node.value))
        found[name] = edges
    return found


def within(module: str, packages) -> bool:
    return any(module == p or module.startswith(p + ".") for p in packages)


def broken_rules(graph: dict) -> list:
    """(rule, module, line, imported) for every import that a NEVER rule forbids."""
    return [
        (rule, module, line, imported)
        for rule, sources_, forbidden in NEVER
        for module, edges in sorted(graph.items())
        if within(module, sources_)
        for line, imported in sorted(edges)
        if within(imported, forbidden)
    ]


def test_no_import_breaks_a_never_rule():
    assert broken_rules(every_import()) == []


def test_each_never_rule_is_seen_when_broken():
    # one import that breaks it, per rule; an importlib load is as good as a statement
    breaking = {
        "dlreward.kyx.synthesis": {(1, "dlreward.build")},
        "dlreward.compiler.language.ast": {(1, "dlreward.compiler.passes.normalise")},
        "dlreward.compiler.passes.scaling": {(1, "dlreward.compiler.backends.model")},
        "dlreward.compiler.backends.model": {(1, "dlreward.compiler.checks.exact")},
        "dlreward.compiler.driver": {(1, "dlreward.kyx")},
        "dlreward.envs.track": {(1, "dlreward.experiments.config")},
        "dlreward.safety": {(1, "dlreward.tools.corpus")},
    }
    assert {rule for rule, *_ in broken_rules(breaking)} == {rule for rule, _, _ in NEVER}
    assert (
        broken_rules(
            {
                "dlreward.kyx.synthesis": {(1, "dlreward.compiler.language.ast")},
                "dlreward.tools.corpus": {(1, "dlreward.build")},
            }
        )
        == []
    )


def test_a_string_naming_a_module_counts_as_its_import():
    graph = every_import()
    loaded = {m for _, m in graph["dlreward.compiler.backends"]}  # its BUILT_IN table
    assert {
        "dlreward.compiler.backends.numba",
        "dlreward.compiler.backends.jax",
        "dlreward.compiler.backends.torch",
    } <= loaded
