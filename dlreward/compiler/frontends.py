"""Front ends: the kinds of file the compiler reads besides `.mx`, chosen by the file's suffix.

The compiler reads `.mx`. A front end turns another kind of file into `.mx` text, together with
the controllers its monitors came from, and registers itself here (`register`) when its
package is imported: `import dlreward.kyx` registers KeYmaera X's `.kyx` and `.key`. The
compiler imports no front end, so `import dlreward.compiler` loads none; the application
(`dlreward.build`, `dlreward.tools.check_generated`, the `dlreward` command) imports the ones
it offers.

The driver asks `front_end_for(filename)` when it compiles a file, the resolver when an `.mx`
file imports one, and the sign test calls a front end's `oracle` on the controllers a
`Compiled` result carries.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class FrontEnd:
    """How the compiler reads one kind of file that is not `.mx`."""

    kind: str  # what the files are, for messages: "KeYmaera X models"
    suffixes: tuple[str, ...]  # the file name endings it reads: (".kyx", ".key")
    # (text, filename, **options) -> (.mx text, {monitor name: the controller it came from});
    # raises MxError on a user error, TypeError on an option it does not know
    translate: Callable[..., tuple[str, dict[str, Any]]]
    # (controller, CompiledMonitor, Model, solver states) -> (states, verdicts, notes): the
    # executable semantics the sign test compares a monitor with; None where there is none
    oracle: Callable[..., tuple[Any, Any, Any]] | None = None


REGISTERED: dict[str, FrontEnd] = {}  # suffix -> FrontEnd


def register(front_end: FrontEnd) -> None:
    """Make the compiler read `front_end`'s suffixes through it (a later one for the same
    suffix replaces the earlier)."""
    for suffix in front_end.suffixes:
        REGISTERED[suffix] = front_end


def front_end_for(filename: str | PathLike[str]) -> FrontEnd | None:
    """The front end registered for `filename`'s suffix; None for an `.mx` file and for any
    other suffix, which the compiler reads as `.mx`."""
    return REGISTERED.get(Path(str(filename)).suffix)


def readable() -> str:
    """What an `.mx` file may import, for messages: `.mx files (and KeYmaera X models: .kyx,
    .key)`."""
    kinds: dict[str, list[str]] = {}
    for suffix, front_end in REGISTERED.items():
        kinds.setdefault(front_end.kind, []).append(suffix)
    also = "; ".join(f"{kind}: {', '.join(suffixes)}" for kind, suffixes in kinds.items())
    return ".mx files" + (f" (and {also})" if also else "")
