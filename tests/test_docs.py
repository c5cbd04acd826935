"""The API reference's page on the generated module (docs/api/generated-module.rst) names its
functions by pattern, written by hand; here the patterns are checked against what a generated
module actually holds (generated/slc_reward.py, and each module a shipped model compiles to):
every pattern names at least one of its functions, every public function or table of it is
named by a pattern, and every name the page gives of the example exists. The build of the whole
reference, warnings as errors, is scripts/docs.sh (run by scripts/test.sh)."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "api" / "generated-module.rst"
PLACEHOLDERS = ("monitor", "safety", "reward", "scaling")


def page_names(text: str) -> set:
    """Every ``name`` of the page that is an identifier or a pattern of one, its call or index
    dropped (``<reward>(..., goal_reward)`` is ``<reward>``, ``<monitor>_ATOMS[id]`` is
    ``<monitor>_ATOMS``), and both sides of ``a is b``; ``MONITORS[m]["arguments"]`` and the
    bare ``<monitor>``, which introduces the placeholder, are none."""
    found = set()
    for literal in re.findall(r"``([^`]+)``", text):
        for part in re.split(r"\s+is\s+", literal):
            match = re.fullmatch(r"((?:<[a-z]+>|[A-Za-z0-9_])+)(\(.*\)|\[[a-z]+\])?", part)
            if match and match[1] != "<monitor>":
                found.add(match[1])
    return found


def expansions(pattern: str, module) -> set:
    """The names a pattern stands for in `module`: each placeholder replaced by every name of
    its table, e.g. `<monitor>_verdict_row` -> `slc_verdict_row`."""
    tables = {
        "monitor": module.MONITORS,
        "safety": module.SAFETY_REWARDS,
        "reward": module.REWARDS,
        "scaling": module.SCALINGS,
    }
    names = {pattern}
    for placeholder in PLACEHOLDERS:
        tag = f"<{placeholder}>"
        names = {
            n.replace(tag, value) for n in names if tag in n for value in tables[placeholder]
        } | {n for n in names if tag not in n}
    return names


def public_names(module) -> set:
    """The module's own public names: functions and tables, not what it imported."""
    return {
        name
        for name, value in vars(module).items()
        if not name.startswith("_")
        and not isinstance(value, type(sys))
        and name not in ("annotations",)
    }


def load_path(path: Path):
    spec = importlib.util.spec_from_file_location(f"docs_check_{path.stem}", path)
    assert spec is not None and spec.loader is not None  # a .py file
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # imports only: numba compiles on a function's first call
    return module


@pytest.fixture(scope="module")
def page() -> set:
    return page_names(PAGE.read_text(encoding="utf-8"))


def check(page: set, module) -> tuple:
    """(patterns that name nothing in `module`, public names of `module` no pattern names)."""
    patterns = {n for n in page if "<" in n}
    named, idle = set(), []
    public = public_names(module)
    for pattern in sorted(patterns):
        hits = expansions(pattern, module) & public
        # a pattern of a kind of reward the module may not have (potential shaping) names
        # nothing there; it must name something in the example module
        if not hits and module.__name__.endswith("slc_reward"):
            idle.append(pattern)
        named |= hits
    plain = {n for n in page if "<" not in n}
    return idle, sorted(public - named - plain)


def test_the_pages_patterns_are_the_example_modules_functions(page):
    module = load_path(ROOT / "generated" / "slc_reward.py")
    idle, unnamed = check(page, module)
    assert idle == [], f"patterns that name no function of slc_reward: {idle}"
    assert unnamed == [], f"functions or tables of slc_reward that the page leaves out: {unnamed}"


def test_every_name_the_page_gives_of_the_example_exists(page):
    # the example's own names (its functions, aliases and tables), as the page writes them
    module = load_path(ROOT / "generated" / "slc_reward.py")
    declared = ("slc", "speed_emphasis", "LCR", "LCRS", "PBRS", "C1", "C2")
    given = {
        n
        for n in page
        if "<" not in n and (n.startswith(tuple(d + "_" for d in declared)) or n.isupper())
    }
    assert {"slc_robustness", "LCR_robustness", "PBRS_potential", "MONITORS"} <= given
    assert sorted(n for n in given if not hasattr(module, n)) == []
    # the aliases the page names are one function under both names
    assert module.LCR_robustness is module.slc_robustness
    assert module.PBRS_potential is module.slc_robustness
    assert module.LCRS_robustness is module.speed_emphasis


@pytest.mark.parametrize(
    "path",
    [p for p in sorted((ROOT / "generated").glob("*_reward.py")) if not p.name.startswith("test_")],
    ids=lambda p: p.stem,
)
def test_every_generated_module_is_named_by_the_pages_patterns(page, path):
    _, unnamed = check(page, load_path(path))
    assert unnamed == []


def test_the_check_finds_a_function_the_page_leaves_out(page):
    module = load_path(ROOT / "generated" / "slc_reward.py")
    without = {n for n in page if n != "<monitor>_defined_batch"}
    assert check(without, module)[1] == ["slc_defined_batch"]
    assert check(page | {"<monitor>_nothing"}, module)[0] == ["<monitor>_nothing"]
