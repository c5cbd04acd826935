"""The compiler's check of its own output (`verify.check_module`) refuses a module into which
code has been smuggled, wherever it lands: the header, a function body, a new function."""

import pytest

from dlreward.compiler import compile_text
from dlreward.compiler.backends.numba.emit import module_context
from dlreward.compiler.backends.verify import check_module
from dlreward.compiler.errors import CompilerBug
from dlreward.compiler.rendering import template_environment

TEXT = "state x, y; param A = 2; monitor m = x - A*y >= 0 | y > 3;"


@pytest.fixture(scope="module")
def generated():
    compiled = compile_text(TEXT, "m.mx")
    context = module_context(compiled)
    source = template_environment().get_template("module.py.j2").render(**context)
    return source, context, compiled


def test_the_untouched_module_passes(generated):
    check_module(*generated)  # raises on failure


def _first_function_body(source: str) -> int:
    """The offset just after the first line of the first `_jit` function's body."""
    start = source.index("def _m_verdict_jit(")
    return source.index("\n", start) + 1


@pytest.mark.parametrize(
    "payload, where",
    [
        ("    print('smuggled')\n", "body"),  # a builtin not allocated (harmless if it ran)
        ("    import os\n", "body"),  # an import in a function
        ("    _math.__class__\n", "body"),  # an attribute outside the vocabulary
        ("    (lambda: 0)()\n", "body"),  # a lambda
        ("def helper():\n    return 1\n", "end"),  # a function the compiler did not name
        ("import os\n", "header"),  # an import in the header
        ("EXTRA = 1\n", "header"),  # a table the compiler did not write
        ("SOURCE = __import__('os').name\n", "header"),  # a table that is code
    ],
)
def test_smuggled_code_is_refused(generated, payload, where):
    source, context, compiled = generated
    if where == "body":
        at = _first_function_body(source)
        doctored = source[:at] + payload + source[at:]
    elif where == "end":
        doctored = source + "\n" + payload
    else:
        at = source.index("\n_min, _max, _abs, ")
        doctored = source[: at + 1] + payload + source[at + 1 :]
    with pytest.raises(CompilerBug):
        check_module(doctored, context, compiled)


def test_a_docstring_that_does_not_read_back_is_refused(generated):
    source, context, compiled = generated
    with pytest.raises(CompilerBug, match="docstring"):
        check_module(source, {**context, "doc": context["doc"] + "x"}, compiled)
