"""The driver: a file's text through every pass but emit, to a `Compiled` result.

Entry points: `compile_text(source, filename, parameters)` and `compile_file(path, parameters)`.
The passes run in pipeline order, parse -> resolve -> normalise -> quantitative (Q) ->
scaling -> rewards, and every scaling function's Def. 4 obligation is discharged; a back end
(`backends`) and the sign test (`checks.signtest`) turn the result into Python source. A file
that is not `.mx` is read through the front end registered for its suffix (`frontends`), which
the driver is handed, never imports.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import MxError
from .frontends import front_end_for
from .language import ast
from .language.parse import parse
from .language.resolve import Model, Monitor, resolve
from .passes.normalise import normalise
from .passes.quantitative import robustness
from .passes.rewards import RewardFunction, SafetyReward, build_rewards

if TYPE_CHECKING:
    from .passes.obligations import Obligation


@dataclass(frozen=True)
class CompiledMonitor:
    monitor: Monitor
    normal: ast.Formula  # after `normalise`
    robustness: ast.Robustness  # Q(normal), Def. 2


@dataclass(frozen=True)
class Compiled:
    """Every stage of one `.mx` file, ready to print or emit."""

    model: Model
    source_name: str  # the file name written into the generated header
    source_sha256: str
    monitors: dict[str, CompiledMonitor]
    safeties: dict[str, SafetyReward]
    rewards: dict[str, RewardFunction]
    obligations: dict[str, Obligation]  # by scaling function
    # monitor -> the controller a front end synthesised it from (a kyx Synthesis): the front
    # end's own object, which only its `oracle` reads
    controllers: dict[str, Any] = field(default_factory=dict)
    # that front end's executable semantics of its controllers, for the sign test
    # (`FrontEnd.oracle`); None for an .mx file
    oracle: Callable[..., tuple[Any, Any, Any]] | None = None


def compile_text(
    source: str,
    filename: str = "<string>",
    parameters: dict[str, float] | None = None,
    **options: Any,
) -> Compiled:
    """Run every pass but emit on `.mx` text; raises `MxError` on any user error.

    A file of a registered front end (`frontends`: `.kyx` and `.key` once `dlreward.kyx` is
    imported) is first turned into `.mx` text by it, and `options` are its own (KeYmaera X's
    choose the archive entry, the HP definition to monitor and the monitor's name)."""
    from .passes.obligations import discharge

    front_end = front_end_for(filename)
    text, oracle = source, None
    controllers: dict[str, Any] = {}
    if front_end is not None:
        text, controllers = front_end.translate(source, filename, **options)
        oracle = front_end.oracle
    elif any(value is not None for value in options.values()):
        raise MxError(
            f"{filename}: an .mx file takes no option "
            + ", ".join(name for name, value in options.items() if value is not None)
        )
    try:
        program = parse(text, filename)
    except MxError as error:
        suffix = Path(filename).suffix
        if front_end is None and suffix not in ("", ".mx"):  # say why it was read as .mx
            error.add_note(
                f"{filename} was read as .mx: no front end for {suffix} files is "
                "registered (dlreward.compiler.frontends)"
            )
        raise
    model = resolve(program, parameters)
    monitors: dict[str, CompiledMonitor] = {}
    for name, monitor in model.monitors.items():
        normal = normalise(monitor.formula, monitor.atoms)
        monitors[name] = CompiledMonitor(monitor, normal, robustness(normal, model.tolerance))
    safeties, rewards = build_rewards(model, lambda name: monitors[name].robustness)
    obligations = {
        name: discharge(function, model.parameters, source_for(model, function))
        for name, function in model.scalings.items()
    }
    digest = hashlib.sha256(source.encode("utf-8", "surrogatepass")).hexdigest()
    return Compiled(
        model,
        Path(filename).name,
        digest,
        monitors,
        safeties,
        rewards,
        obligations,
        controllers,
        oracle,
    )


def read_source(path: str | PathLike[str]) -> str:
    """The text of an `.mx` file; an unreadable file is a user error, not a traceback. A
    UTF-8 byte order mark (which some Windows editors write) is not part of the text."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise MxError(f"cannot read {path}: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _not_utf8(path, raw, exc) from None
    return text[1:] if text.startswith("\ufeff") else text


def _not_utf8(path: str | PathLike[str], raw: bytes, error: UnicodeDecodeError) -> MxError:
    """Where the first byte that is not UTF-8 sits, as an editor counts: line and column,
    with the line shown (its undecodable bytes as U+FFFD) and a caret under the byte."""
    line_start = raw.rfind(b"\n", 0, error.start) + 1
    line = raw.count(b"\n", 0, error.start) + 1
    before = raw[line_start : error.start].decode("utf-8")
    shown = raw.decode("utf-8", "replace")
    offset = len(raw[: error.start].decode("utf-8", "replace"))
    span = ast.Span(str(path), line, len(before) + 1, offset, offset + 1)
    return MxError(
        f"not UTF-8 text: byte {raw[error.start : error.start + 1]!r} "
        f"({error.reason}); save the file as UTF-8",
        span,
        shown,
    )


def compile_file(
    path: str | PathLike[str], parameters: dict[str, float] | None = None, **options: Any
) -> Compiled:
    return compile_text(read_source(path), str(path), parameters, **options)


def source_for(model: Model, function: ast.ScalingFunction) -> str:
    """The text a declaration was written in (it may come from an imported file)."""
    span = function.span
    if span is None or span.file == model.file:
        return model.source
    return model.sources.get(span.file, "")
