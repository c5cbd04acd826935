"""The back ends: a `Compiled` model to the source of a module for one target, registered by
name as the front ends are by suffix (`compiler/frontends.py`).

`model` is the module model every back end prints (families of statements, their functions
and names, `names`); `python_printer` holds the code printers of the Python back ends;
`numba/` writes the scalar and batch module (and hands the families of monitors of many
atoms to `llvm/`); `jax/` and `torch/` write the array modules through `arrays`; `verify`
checks a generated module before it is returned.

A back end is a package here that calls `register(BackEnd(...))` when imported, and one line
in `BUILT_IN` (its name and package), so that `--target` lists it without importing any back
end (they import jinja2 and their printers). `back_end(name)` imports it on first use;
docs/backends.md has the recipe.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

BUILT_IN = {
    "numba": "dlreward.compiler.backends.numba",
    "jax": "dlreward.compiler.backends.jax",
    "torch": "dlreward.compiler.backends.torch",
}


@dataclass(frozen=True)
class BackEnd:
    """How the compiler writes a module for one target."""

    name: str  # the `--target` name: "numba"
    summary: str  # what the module holds, for `dlreward compile --help`
    # (compiled, **options) -> the module's source, checked; options are the back end's own
    module_source: Callable[..., str]
    needs: tuple[str, ...] = ()  # what the generated module imports besides numpy: ("numba",)


REGISTERED: dict[str, BackEnd] = {}  # name -> BackEnd


def register(back_end: BackEnd) -> None:
    """Make `back_end` the one of its name (a later one replaces the earlier)."""
    REGISTERED[back_end.name] = back_end


def targets() -> tuple[str, ...]:
    """Every target's name, the built-in ones first, without importing any back end."""
    return tuple(BUILT_IN) + tuple(n for n in REGISTERED if n not in BUILT_IN)


def back_end(name: str) -> BackEnd:
    """The back end of `name`, its package imported on first use."""
    if name not in REGISTERED and name in BUILT_IN:
        importlib.import_module(BUILT_IN[name])
    if name not in REGISTERED:
        raise ValueError(f"unknown target {name!r}; targets: {', '.join(targets())}")
    return REGISTERED[name]
