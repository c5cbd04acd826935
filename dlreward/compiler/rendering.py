"""The jinja2 environment every generated file is rendered in (the modules of every back end,
the sign tests), with the filters that keep user text data: `docstring` (a triple-quoted literal
nothing in the text can end), `comment`, `repr`, `floats` (`float_literal`) and `zip`; and the
toolchain line every header carries (`toolchain.header_line`)."""

from __future__ import annotations

from typing import Any, SupportsFloat

import jinja2

from . import toolchain


def template_environment() -> jinja2.Environment:
    environment = jinja2.Environment(
        loader=jinja2.PackageLoader("dlreward", "templates"),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
    )
    environment.filters["repr"] = repr
    environment.filters["docstring"] = docstring
    environment.filters["comment"] = comment
    environment.filters["zip"] = lambda first, second: list(zip(first, second, strict=True))
    environment.filters["floats"] = float_literal
    environment.globals["toolchain"] = toolchain.header_line()
    return environment


def docstring(text: str) -> str:
    """A triple-quoted literal whose value is `text`; nothing in `text` can end it.

    Backslashes and double quotes are escaped, line feeds kept, every other character that is
    not printable (control characters, line separators, lone surrogates) written as an escape.
    """
    out = []
    for char in text:
        if char == "\\":
            out.append("\\\\")
        elif char == '"':
            out.append('\\"')
        elif char == "\n" or char.isprintable():
            out.append(char)
        else:
            out.append(char.encode("unicode_escape", "backslashreplace").decode("ascii"))
    return '"""' + "".join(out) + '"""'


def float_literal(value: SupportsFloat | list[Any] | tuple[Any, ...]) -> str:
    """A (nested) list of floats as a Python literal, with `math.inf` for infinities."""
    if isinstance(value, (list, tuple)):
        inner = ", ".join(float_literal(v) for v in value)
        return (
            f"({inner},)"
            if isinstance(value, tuple) and len(value) == 1
            else (f"({inner})" if isinstance(value, tuple) else f"[{inner}]")
        )
    value = float(value)
    if value != value:
        return "math.nan"
    if value in (float("inf"), float("-inf")):
        return "math.inf" if value > 0 else "-math.inf"
    return repr(value)


def comment(text: str) -> str:
    """Text for a `#` comment: `repr`-quoted, so that no line break can end the comment."""
    return ascii(text)
