"""The compiler checks its own output before anyone imports it.

Entry points: `check_module(source, context, compiled)`, called by the numba emitter, and
`check_array_module(source, context)`, by the array one (JAX, PyTorch); the LLVM back end
adds the check of its kernels (`llvm/check.py`, through the context's `llvm`). A reward
module is trusted blindly by whoever trains with it, so three things must hold for every input
the compiler accepts, and are checked rather than assumed:

1. **It is Python.** It compiles.
2. **User text is data, never code.** Every identifier in the module is one the emitter
   allocated (the template's own vocabulary, the temporaries it numbers, the public and private
   names of this model, the Python names of its arguments and parameters); the module docstring
   reads back as exactly the text the emitter meant; every table is a literal. A file name or an
   atom text that broke out of its string would introduce identifiers outside that set. The
   header (docstring, imports, tables) is checked on its syntax tree; the functions below it,
   which are most of a large module, on the names their compiled code objects record
   (`co_names`, `co_varnames`, ...: every identifier the code can reach is one of them), which
   is several times cheaper than building Python's syntax tree of 10^5 lines.
3. **It imports and runs.** The module is executed with numba replaced by plain Python and
   every public function is called once; only the errors that bad arithmetic raises in plain
   Python (a zero division, an overflow, a domain error) or the module's own ValueError may
   come out.

A failure is a bug in dlreward (`CompilerBug`), reported instead of writing a broken module.
"""

from __future__ import annotations

import ast as pyast
import importlib.util
import re
import sys
import types
import warnings
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from ..errors import CompilerBug
from ..language.functions import FUNCTIONS

if TYPE_CHECKING:
    from ..driver import Compiled
    from .model import Function

Context = dict[str, Any]  # what a back end renders its template with (names to values)

# Names the template itself uses (locals of its helpers, aliases of builtins, modules).
TEMPLATE_NAMES = frozenset(
    """
_math _np _njit _min _max _abs _float _range _len _zip _tuple _int _ValueError _TypeError
_globals _lazy _real_root _columns _parameters _raise_for_row
math numpy numba njit min max abs float range len zip tuple int ValueError TypeError globals
dict name dispatcher signature first_call arguments entry x exponent odd magnitude function
names values v arrays a n shapes error floats value core columns parameters row c
_c _i _q _verdict _atom _result _out _cols _params _row _values _r _bad cache error_model inline
isfinite cbrt exp inf nan pow broadcast_arrays asarray float64 ascontiguousarray shape ndim
empty bool_ int64 compile r dtype join array
_output _isinstance _type _any isinstance type any out rows columns shown ndarray flags
c_contiguous writeable may_share_memory __name__
_batch _finite _least _greatest kernel check culprit size result found read owner message
parameter_names parameter_values flatnonzero candidate candidate_atom atom
builtins _builtins bool _Float _Bool _Int _Array
""".split()
) | {f.python.rpartition(".")[2] for f in FUNCTIONS.values()}  # `_math.sqrt`

_NUMBERED = re.compile(r"^_[tusrbvax]\d+$")


def check_module(source: str, context: Context, compiled: Compiled) -> None:
    import numpy  # loaded only to run a module's check: compiling alone does not need it

    header = _parse(_header_text(source))
    code = _compile(source, context["source_name"])
    large = context.get("llvm")  # the large families' kernels (`llvm.attach.LargeFamilies`)
    allowed = (
        TEMPLATE_NAMES
        | _allocated_names(context)
        | (large.template_names if large is not None else frozenset())
    )
    _check_identifiers(header, allowed)
    _check_code_names(code, allowed)
    _check_header(header, context, only_tables=True)
    with warnings.catch_warnings(), numpy.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # plain-Python float warnings of the trial calls
        _run_without_numba(code, context, compiled)


# The template's first statement after its tables: the header is everything before it.
_HEADER_END = "\n_min, _max, _abs, "


def _header_text(source: str) -> str:
    end = source.find(_HEADER_END)
    if end < 0:
        raise CompilerBug("the generated module lacks the template's header")
    return source[: end + 1]


def _compile(source: str, name: str) -> types.CodeType:
    try:
        return compile(source, f"<generated from {name!r}>", "exec")
    except SyntaxError as error:
        raise CompilerBug(f"the generated module is not valid Python: {error}") from None


# Code objects the template's comprehensions make; a lambda or a class would be a user's.
_ANONYMOUS = frozenset({"<module>", "<genexpr>", "<listcomp>", "<dictcomp>", "<setcomp>"})


def _check_code_names(code: types.CodeType, allowed: frozenset[str]) -> None:
    """Every identifier of every code object in `code` (module, functions, comprehensions)."""
    pending = [code]
    while pending:
        current = pending.pop()
        if current.co_name not in _ANONYMOUS and current.co_name not in allowed:
            raise CompilerBug(
                f"the generated module defines {current.co_name!r} "
                f"(line {current.co_firstlineno}), which the compiler did not "
                "allocate"
            )
        for name in (
            current.co_names + current.co_varnames + current.co_cellvars + current.co_freevars
        ):
            if name not in allowed and name not in _CODE_NAMES and not _NUMBERED.match(name):
                raise CompilerBug(
                    f"the generated module uses an identifier the compiler did "
                    f"not allocate: {name!r} (in {current.co_name}, from line "
                    f"{current.co_firstlineno})"
                )
        pending += [c for c in current.co_consts if isinstance(c, types.CodeType)]


# Names Python's compiler itself records: the docstring's, a comprehension's iterator.
_CODE_NAMES = frozenset({"__doc__", ".0"})


def _parse(source: str) -> pyast.Module:
    try:
        return pyast.parse(source)
    except SyntaxError as error:
        raise CompilerBug(f"the generated module is not valid Python: {error}") from None


def _allocated_names(context: Context) -> frozenset[str]:
    names: set[str] = set()
    for name, _ in context["tables"]:
        names.add(name)
    names |= set(context["parameters"])
    for s in context["scalings"]:
        names |= {
            s["public"],
            f"_{s['public']}_jit",
            f"_{s['public']}_entry",
            f"_scaling_{s['name']}",
        }
        names |= set(s["parameters"])
    for family in context["families"]:
        names |= {
            f"{family.name}_{suffix}"
            for suffix in ("family", "family_scalar", "check", "deciding", "components", "atoms")
        }
        if family.llvm:
            names.add(family.llvm["variable"])
            names |= {
                f"{family.name}_{d['name']}_{form}"
                for d in family.llvm["drivers"]
                for form in ("row", "batch")
            }
        if family.components_name:
            names.add(family.components_name)
        names |= set(family.arguments) | set(family.parameters)
        names |= {s.target for s in family.statements}
    for function in context["functions"]:
        base = function.name
        names |= {base, f"{base}_row", f"{base}_batch"}
        names |= {
            f"_{base}_{suffix}" for suffix in ("jit", "entry", "row_jit", "row_entry", "kernel")
        }
        names |= set(function.extra)
        if function.size_argument:
            names.add(function.size_argument)
        names.add(function.out_argument)
    return frozenset(names)


def _check_identifiers(tree: pyast.Module, allowed: frozenset[str]) -> None:
    for node in pyast.walk(tree):
        found: list[str] = []
        if isinstance(node, pyast.Name):
            found.append(node.id)
        elif isinstance(node, pyast.arg):
            found.append(node.arg)
        elif isinstance(node, (pyast.FunctionDef, pyast.ClassDef)):
            found.append(node.name)
        elif isinstance(node, pyast.Attribute):
            found.append(node.attr)
        elif isinstance(node, pyast.keyword) and node.arg is not None:
            found.append(node.arg)
        elif isinstance(node, pyast.alias):
            found += [node.name, node.asname or node.name]
        elif isinstance(
            node, (pyast.Lambda, pyast.ClassDef, pyast.Global, pyast.Nonlocal, pyast.Import)
        ) and not _is_our_import(node):
            raise CompilerBug(f"unexpected {type(node).__name__} in the generated module")
        for name in found:
            if name not in allowed and not _NUMBERED.match(name):
                raise CompilerBug(
                    f"the generated module uses an identifier the compiler did "
                    f"not allocate: {name!r} (line {getattr(node, 'lineno', '?')})"
                )


def _is_our_import(node: pyast.AST) -> bool:
    return isinstance(node, pyast.Import) and [a.name for a in node.names] in (
        ["builtins"],
        ["math"],
        ["numpy"],
    )


def _check_header(tree: pyast.Module, context: Context, only_tables: bool = False) -> None:
    """The docstring reads back as written and every table is a literal; `only_tables`: `tree`
    is the numba module's header, whose assignments must be exactly the tables, in order."""
    body = tree.body
    if not body or pyast.get_docstring(tree, clean=False) != context["doc"]:
        raise CompilerBug("the generated module's docstring does not read back as written")
    assigned = [
        s.targets[0].id if len(s.targets) == 1 and isinstance(s.targets[0], pyast.Name) else None
        for s in body
        if isinstance(s, pyast.Assign)
    ]
    if only_tables and assigned != [name for name, _ in context["tables"]]:
        raise CompilerBug("the generated module's header does not hold exactly its tables")
    for statement in body:
        if (
            isinstance(statement, pyast.Assign)
            and len(statement.targets) == 1
            and isinstance(statement.targets[0], pyast.Name)
            and statement.targets[0].id in dict(context["tables"])
        ):
            try:
                pyast.literal_eval(statement.value)
            except ValueError:
                raise CompilerBug(f"table {statement.targets[0].id} is not a literal") from None


class _PlainDispatcher:
    """What `numba.njit` returns in the self-check: the Python function, callable as is."""

    def __init__(self, function: Callable[..., Any]) -> None:
        self.function = function

    def __call__(self, *arguments: Any) -> Any:
        return self.function(*arguments)

    def compile(self, signature: object) -> Callable[..., Any]:
        return self.function


def _plain_njit(*args: Any, **options: Any) -> _PlainDispatcher | type[_PlainDispatcher]:
    if args and callable(args[0]):
        return _PlainDispatcher(args[0])
    return _PlainDispatcher


_EXPECTED = (ValueError, ArithmeticError)  # the module's errors; plain-Python float errors


def plain_module(source: str | types.CodeType, name: str = "<generated>") -> dict[str, Any]:
    """The namespace of a generated module (its source or its code object) executed with numba
    replaced by plain Python."""
    fake_numba = types.ModuleType("numba")
    fake_numba.njit = _plain_njit  # type: ignore[attr-defined]  # a module made here

    def importer(module: str, *args: Any, **kwargs: Any) -> types.ModuleType:
        if module == "numba":
            return fake_numba
        return __import__(module, *args, **kwargs)

    builtins = dict(
        vars(__builtins__) if isinstance(__builtins__, types.ModuleType) else __builtins__
    )
    builtins["__import__"] = importer
    namespace: dict[str, Any] = {"__name__": "_dlreward_selfcheck", "__builtins__": builtins}
    code = source if isinstance(source, types.CodeType) else _compile(source, name)
    exec(code, namespace)  # noqa: S102 - our own output, identifiers checked first
    return namespace


def _run_without_numba(code: types.CodeType, context: Context, compiled: Compiled) -> None:
    try:
        namespace = plain_module(code, context["source_name"])
    except Exception as error:
        raise CompilerBug(
            f"the generated module does not import: {type(error).__name__}: {error}"
        ) from None
    large = context.get("llvm")
    if large is not None:  # their IR checked, their kernels interpreted (no machine code here)
        large.check(context)
        namespace["_llvm_load"] = large.loader(context)
    for function in context["functions"]:
        _call_each_form(namespace, function)
    for scaling in context["scalings"]:
        _call(namespace[scaling["public"]], (1.0,), scaling["public"])


def _call_each_form(namespace: dict[str, Any], function: Function) -> None:
    import numpy  # loaded only to run a module's check: compiling alone does not need it

    values = [1.0] * len(function.arguments)
    _call(namespace[function.name], values, function.name)
    _call(
        namespace[f"{function.name}_row"],
        (numpy.array(values, dtype=numpy.float64),),
        function.name + "_row",
    )
    if function.size_argument:
        _call(
            namespace[f"{function.name}_batch"],
            (),
            function.name + "_batch",
            {function.size_argument: 2},
        )
    else:
        _call(
            namespace[f"{function.name}_batch"],
            [numpy.ones(2)] * len(values),
            function.name + "_batch",
        )


def _call(
    function: Callable[..., Any],
    arguments: Sequence[Any],
    name: str,
    keywords: dict[str, Any] | None = None,
) -> None:
    try:
        function(*arguments, **(keywords or {}))
    except _EXPECTED:
        pass
    except Exception as error:
        raise CompilerBug(f"{name} fails when called: {type(error).__name__}: {error}") from None
    finally:
        sys.modules.pop("_dlreward_selfcheck", None)


# ------------------------------------------------------------------ array targets

ARRAY_TEMPLATE_NAMES = frozenset(
    """
_math _jnp _torch jax numpy torch math _ValueError _float _int _len _range _bool _inf _finite
_arrays _real_root _first_bad _raise_at ValueError float int len range bool isfinite
values v arrays dtype zero tensors device x exponent odd safe magnitude value mask bad
function check arguments parameters message valid error result_type zeros asarray
broadcast_arrays astype shape is_floating_point float64 int64 as_tensor broadcast_tensors
where abs ones_like zeros_like full_like nonzero reshape all minimum maximum clamp exp max
cbrt _r _zero _true _false _zero_bool _izero _verdict _q _valid _atom _result r inf Tensor
a _isinstance _list isinstance list promote_types tensor _want_valid
_builtins _Float _Bool _Array _ArrayLike ndarray tuple
""".split()
) | {f.array for f in FUNCTIONS.values()}
_ARRAY_NUMBERED = re.compile(r"^_[tusrbvacp]\d+$")


def check_array_module(source: str, context: Context) -> None:
    """The checks of `check_module` for a JAX or PyTorch module; it is run only where the
    target library is installed (compiling for it does not need it)."""
    tree = _parse(source)
    allowed = (
        ARRAY_TEMPLATE_NAMES
        | _allocated_names(context)
        | {f.check_argument for f in context["functions"]}
        | {f"{f.name}_checked" for f in context["functions"]}
    )
    for node in pyast.walk(tree):
        names: list[str] = []
        if isinstance(node, pyast.Name):
            names.append(node.id)
        elif isinstance(node, pyast.arg):
            names.append(node.arg)
        elif isinstance(node, pyast.FunctionDef):
            names.append(node.name)
        elif isinstance(node, pyast.Attribute):
            names.append(node.attr)
        elif isinstance(node, pyast.keyword) and node.arg is not None:
            names.append(node.arg)
        for name in names:
            if name not in allowed and not _ARRAY_NUMBERED.match(name):
                raise CompilerBug(
                    f"the generated {context['target']} module uses an "
                    f"identifier the compiler did not allocate: {name!r}"
                )
    _check_header(tree, context)
    library = "jax" if context["target"] == "jax" else "torch"
    if importlib.util.find_spec(library) is None:
        return
    namespace: dict[str, Any] = {"__name__": "_dlreward_selfcheck"}
    try:
        exec(compile(source, f"<generated from {context['source_name']!r}>", "exec"), namespace)  # noqa: S102 - our own output, identifiers checked above
    except Exception as error:
        raise CompilerBug(
            f"the generated {library} module does not import: {type(error).__name__}: {error}"
        ) from None
    for function in context["functions"]:
        arguments = [1.0] * len(function.arguments)
        _call(namespace[function.name], arguments, function.name)
    for scaling in context["scalings"]:
        _call(namespace[scaling["public"]], (1.0,), scaling["public"])
