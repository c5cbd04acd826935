"""User errors with positions: every message names file, line and column and shows a caret."""

from __future__ import annotations

from .language.ast import Span


class MxError(Exception):
    """An error in an `.mx` source (syntax, names, arity, proof obligations).

    The CLI prints `str(error)` and exits 1; no Python traceback reaches the user.
    """

    def __init__(
        self, message: str, span: Span | None = None, source: str = "", length: int = 1
    ) -> None:
        self.message = message
        self.span = span
        self.source = source
        self.length = max(1, length)
        super().__init__(self.render())

    def render(self) -> str:
        if self.span is None:
            return f"error: {self.message}"
        return positioned_message(self.message, self.span, self.source, self.length)


def positioned_message(message: str, span: Span, source: str, length: int = 1) -> str:
    """`file:line:column: error: message`, then the source line with a caret under `length`
    characters from the column: how every positioned error of the package reads."""
    where = f"{span.file}:{span.line}:{span.column}"
    lines = source.split("\n")  # as the parser counts lines: '\f' is no line break
    text = lines[span.line - 1] if 0 < span.line <= len(lines) else ""
    width = min(max(1, length), max(1, len(text) - span.column + 1))
    caret = " " * (span.column - 1) + "^" * width
    text = text.rstrip("\r")
    return f"{where}: error: {message}\n    {_printable(text)}\n    {caret}"


def error_at(message: str, span: Span | None, source: str) -> MxError:
    """An error underlining the whole node at `span` (up to the end of its first line)."""
    length = (span.end - span.start) if span is not None else 1
    return MxError(message, span, source, length)


def _printable(text: str) -> str:
    """The source line with control characters shown as spaces, so the caret stays aligned
    and nothing in the line can move the terminal's cursor; unencodable characters escaped."""
    shown = "".join(" " if (ord(c) < 32 or 0x7F <= ord(c) < 0xA0) else c for c in text)
    return shown.encode("utf-8", "backslashreplace").decode("utf-8")


class CompilerBug(Exception):
    """A generated module failed the compiler's own check (`backends/verify.py`): a bug in
    dlreward, reported instead of writing a broken module."""
