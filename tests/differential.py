"""Differential testing of a generated module against the exact reference (`exact.py`).

`disagreements(module, compiled, monitor, columns)` evaluates the monitor's verdict and Q with
the module's batch functions and with the exact reference at every row, and lists the rows
where they disagree beyond what float64 rounding allows:

* where the reference's verdict is decided, the module's must equal it;
* the module's Q must lie in the reference's interval (exact value +- the derived error bound);
* where the exact value does not exist (a zero denominator) the module must say `defined`
  False and raise; where the module says False, the reference must call the state undefined or
  one where float64 may overflow or divide by a rounded zero.
"""

from __future__ import annotations

import numpy as np

from dlreward.compiler.checks import exact

_REFERENCES: dict = {}


def reference_at(compiled, monitor: str, values: dict):
    """(verdict or None, Interval) or "undefined"."""
    key = (id(compiled), monitor)
    if key not in _REFERENCES:
        cm, model = compiled.monitors[monitor], compiled.model
        _REFERENCES[key] = (
            compiled,
            exact.MonitorReference(cm.normal, cm.robustness, model.parameters, model.tolerance),
        )
    try:
        return _REFERENCES[key][1].evaluate(values)
    except exact.Undefined:
        return "undefined"


def disagreements(
    module, compiled, monitor: str, columns, limit: int = 10, counts: dict | None = None
) -> list:
    """The rows where module and reference disagree; `counts` (if given) receives how often
    the reference's verdict was True, False, None (undecided) or the state undefined."""
    cm = compiled.monitors[monitor]
    functions = {
        role: getattr(module, name) for role, name in module.MONITORS[monitor]["functions"].items()
    }
    arguments = cm.monitor.arguments
    columns = [np.asarray(c, dtype=np.float64) for c in columns]
    defined = getattr(module, module.MONITORS[monitor]["functions"]["defined"] + "_batch")(*columns)
    inside = [c[defined] for c in columns]
    verdicts = getattr(module, functions["verdict"].__name__ + "_batch")(*inside)
    qs = getattr(module, functions["robustness"].__name__ + "_batch")(*inside)
    problems = []
    index_inside = np.flatnonzero(defined)
    position = {int(row): k for k, row in enumerate(index_inside)}
    for row in range(len(columns[0]) if columns else 0):
        values = {name: float(c[row]) for name, c in zip(arguments, columns, strict=True)}
        reference = reference_at(compiled, monitor, values)
        if counts is not None:
            key = reference if reference == "undefined" else reference[0]
            counts[key] = counts.get(key, 0) + 1
        if not defined[row]:
            if reference != "undefined" and not reference[1].may_fail:
                problems.append((values, "module says undefined, the exact value exists"))
            continue
        if reference == "undefined":
            problems.append((values, "the exact value does not exist, the module computed one"))
            continue
        verdict, interval = reference
        k = position[row]
        if verdict is not None and bool(verdicts[k]) != verdict:
            problems.append((values, f"verdict {bool(verdicts[k])}, exactly {verdict}"))
        if not interval.contains(float(qs[k])):
            problems.append(
                (values, f"Q = {qs[k]!r}, exactly in [{interval.low!r}, {interval.high!r}]")
            )
        if len(problems) >= limit:
            break
    return problems


def random_columns(rng, count: int, rows: int) -> list:
    """Wide floats, small integers (ties and exact zeros) and tenths, mixed."""
    columns = []
    for _ in range(count):
        wide = rng.uniform(-50.0, 50.0, rows)
        small = rng.integers(-3, 4, rows).astype(np.float64)
        pick = rng.integers(0, 3, rows)
        columns.append(np.where(pick == 0, wide, np.where(pick == 1, small, np.round(wide, 1))))
    return columns
