"""From hybrid systems models to reward: KeYmaera X archives to ModelPlex controller monitors.

    reader.parse_archive  .kyx/.key text -> entries (definitions, program variables, problem);
                          a KeYmaera 3 problem file through key3.parse_entries
    elaborate.resolve_entry  names bound, definitions expanded
    synthesis.synthesise  ModelPlex's <body, plant for duration 0> ⋀ x = xpost over BV(body)
                          by the dL axioms -> a quantifier-free monitor
    model_monitor         kind "model": <ctrl; plant> ⋀ x = xpost, the plant by its ODE's
                          solution (kind "plant": the controller's choices free)
    monitor_text.mx_source  that monitor as `.mx` text, printed in KeYmaera X syntax
    archive.archive_text  an entry as a KeYmaera X archive (`dlreward convert`)
    semantics.accepts     an independent executable semantics of ctrl, for the sign test
    oracle.oracle_states  the states the sign test compares the monitor and ctrl on

`monitor_of(text, filename)` runs them all; `dlreward monitor model.kyx -o model.mx` and
`dlreward compile model.kyx -o reward.py` are the command lines, and an `.mx` file may
`import "model.kyx";` to add rewards to the synthesised monitor.

Importing this package registers it with the compiler as the front end of `.kyx` and `.key`
files (`FRONT_END`, `dlreward.compiler.frontends`): the compiler itself never imports it.
"""

from __future__ import annotations

from ..compiler.errors import MxError
from ..compiler.frontends import FrontEnd, register
from .elaborate import resolve_entry
from .model_monitor import model_monitor  # registers the monitor kinds "model" and "plant"
from .monitor_text import mx_source
from .oracle import oracle_states
from .reader import parse_archive
from .synthesis import Synthesis, synthesise

KYX_SUFFIXES = (".kyx", ".key")


def select_entry(entries: list, name: str | None, filename: str):
    if name is None:
        return entries[0]
    for entry in entries:
        if entry.name == name:
            return entry
    raise MxError(
        f"{filename}: no entry named {name!r} (entries: "
        + ", ".join(repr(e.name) for e in entries)
        + ")"
    )


def monitor_of(
    text: str,
    filename: str = "<string>",
    entry: str | None = None,
    controller: str | None = None,
    monitor: str | None = None,
    reduced: bool = False,
    kind: str = "controller",
    tolerance: float | None = None,
) -> tuple:
    """(`.mx` text, Synthesis) of one entry of a KeYmaera X file. `reduced` gives the weaker
    monitor over the controller alone, `kind` "model" or "plant" the model monitor
    (docs/semantics.md); `tolerance` declares `tolerance ε;` in the `.mx` text."""
    chosen = select_entry(parse_archive(text, filename), entry, filename)
    synthesis = synthesise(resolve_entry(chosen), controller, reduced, kind)
    return mx_source(synthesis, monitor or controller or "ctrl", tolerance), synthesis


def translate(
    text: str,
    filename: str,
    entry: str | None = None,
    controller: str | None = None,
    monitor: str | None = None,
    kind: str = "controller",
    tolerance: float | None = None,
) -> tuple:
    """The front end's part of a compile: (`.mx` text, {monitor name: its Synthesis})."""
    mx, synthesis = monitor_of(
        text, filename, entry, controller, monitor, kind=kind, tolerance=tolerance
    )
    return mx, {monitor or controller or "ctrl": synthesis}


FRONT_END = FrontEnd("KeYmaera X models", KYX_SUFFIXES, translate, oracle_states)
register(FRONT_END)

__all__ = [
    "monitor_of",
    "parse_archive",
    "resolve_entry",
    "synthesise",
    "mx_source",
    "model_monitor",
    "Synthesis",
    "KYX_SUFFIXES",
    "FRONT_END",
]
