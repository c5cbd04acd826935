"""Python names for the names of an `.mx` file, and the public names of a generated module.

Any identifier KeYmaera X admits is accepted as written (`lambda`, `in`, `None`, `np`, `min`,
`t0`). The generated code keeps them apart from its own names the way sympy's code printers do
(`_print_Symbol` renames reserved words), in the printer and not in the language:

* every name the emitter invents starts with `_` (temporaries `_t3`, loop index `_i`, modules
  `_np`, builtins `_min`), and no `.mx` name can start with `_`;
* a `.mx` name becomes the Python name `python_name(name)`: itself, with `_` appended when it is a
  Python keyword or already ends in `_`. That map is injective and never yields a keyword.

So a user's `t0`, `out`, `range` or `np` can shadow nothing the generated code refers to, and
two different `.mx` names never become one Python name. The public names of a module
(`m_verdict`, `LCR_batch`, `MONITORS`) can still collide with each other (`safety m_verdict`
beside `monitor m`): `public_names` finds those and reports both declarations.
"""

from __future__ import annotations

from collections.abc import Iterable

from ..errors import MxError, error_at
from ..language.ast import Span
from ..language.resolve import Model
from ..reward_kinds import reward_kind

# Tables every generated module defines; no declaration may be called like one of them.
TABLES = (
    "COMPILER_VERSION",
    "SOURCE",
    "SOURCE_SHA256",
    "PARAMETERS",
    "TOLERANCE",
    "MONITORS",
    "SAFETY_REWARDS",
    "REWARDS",
    "SCALINGS",
    "PYTHON_NAMES",
)

# Variants of every public scalar function.
VARIANTS = ("", "_batch", "_row")

# Python's reserved words, spelled out rather than read from `keyword`, so that the generated
# bytes do not depend on the Python version that compiles.
RESERVED = frozenset(
    """False None True and as assert async await break class continue def del
elif else except finally for from global if import in is lambda nonlocal not or pass raise
return try while with yield""".split()
)


def python_name(name: str) -> str:
    """The Python identifier of a `.mx` name (injective; never a keyword, never `_`-led)."""
    if name in RESERVED or name.endswith("_"):
        return name + "_"
    return name


def fresh(wanted: str, taken: Iterable[str]) -> str:
    """`wanted`, or `wanted_` if a user name took it: `wanted_` is never the Python name of
    a `.mx` name unless `wanted` ends in `_` or is a keyword, which our own names never are."""
    taken = set(taken)
    name = wanted
    while name in taken:
        name += "_"
    return name


def monitor_functions(monitor: str) -> dict[str, str]:
    """Role -> public name of the functions generated for one monitor."""
    return {
        "verdict": f"{monitor}_verdict",
        "robustness": f"{monitor}_robustness",
        "deciding_atom": f"{monitor}_deciding_atom",
        "defined": f"{monitor}_defined",
        "components": f"{monitor}_components",
    }


def reward_functions(reward: str, kind: str) -> dict[str, str]:
    """Role -> public name of the functions generated for one reward declaration: one per
    role of its kind (`reward_kinds.RewardKind.roles`)."""
    return {role.name: reward + role.suffix for role in reward_kind(kind).roles}


def public_names(model: Model) -> dict[str, str]:
    """Every module-level name a compiled model defines -> the declaration it comes from.

    Raises `MxError` at the later (in source order) of two declarations whose generated names
    collide, or at a declaration whose name would replace a generated table.
    """
    claims: list[tuple[str, str, tuple[str, ...]]] = []  # (declared, generated name, variants)
    for name in model.scalings:
        claims.append((name, name, ("",)))
    for name in model.monitors:
        claims += [(name, public, VARIANTS) for public in monitor_functions(name).values()]
        claims.append((name, f"{name}_ATOMS", ("",)))
    for name in model.safeties:
        claims.append((name, name, VARIANTS))
    for name, reward in model.rewards.items():
        claims += [
            (name, public, VARIANTS) for public in reward_functions(name, reward.kind).values()
        ]
    claims.sort(key=lambda claim: _source_order(model, claim[0]))
    owners: dict[str, str] = {}
    for declared, name, variants in claims:
        kind, span = model.declarations.get(declared, ("declaration", None))
        for variant in variants:
            full = python_name(name + variant)
            if full in TABLES:
                raise _collision(
                    model,
                    span,
                    f"{kind} '{declared}' would replace the generated table {full}: rename it",
                )
            if full in owners and owners[full] != declared:
                other = owners[full]
                other_kind = model.declarations.get(other, ("declaration", None))[0]
                raise _collision(
                    model,
                    span,
                    f"{kind} '{declared}' generates the name {full}, "
                    f"which {other_kind} '{other}' generates too: "
                    "rename one of them",
                )
            owners[full] = declared
    return owners


def _source_order(model: Model, declared: str) -> tuple[int, str, int]:
    """Declarations of imported files first (they are read first), then by position."""
    _, span = model.declarations.get(declared, ("", None))
    if span is None:
        return (0, "", 0)
    return (0 if span.file != model.file else 1, span.file, span.start)


def _collision(model: Model, span: Span | None, message: str) -> MxError:
    source = model.sources.get(span.file, model.source) if span is not None else ""
    return error_at(message, span, source)
