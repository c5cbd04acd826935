"""Time of controller-monitor synthesis from KeYmaera X models (`dlreward monitor`'s benchmark).

Run as `python benchmarks/bench_synthesis.py` from the repository root (under a minute). For
each shipped `models/*.kyx` and for synthetic controllers of growing size it measures, best of
five runs on one core:

  * synthesis: parse the archive, expand definitions, apply the dL axioms (and z3's
    quantifier elimination where a quantifier is left), print the `.mx` text;
  * compile: the baseline of the ratio, compiling that `.mx` text to the numba module source
    (parse, normalise, Q, scaling, emit; no sign test, no numba compilation).

The target is under 1 s of synthesis for a model that needs no quantifier elimination. The table
is printed and written to `benchmarks/results_synthesis.md`.
"""

from __future__ import annotations

import pathlib
import platform
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dlreward.compiler import compile_text  # noqa: E402
from dlreward.compiler.backends.numba import module_source  # noqa: E402  (after sys.path)
from dlreward.kyx import monitor_of  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results_synthesis.md"
TARGET_S = 1.0
BRANCHES = (10, 100, 1000)


def wide_controller(branches: int) -> str:
    """`{?x <= k; a := *; ?-k <= a & a <= k;} ++ ...` with one branch per k: a nested choice of
    `branches` nondeterministic assignments (each pinned by `a = apost`, no QE)."""
    choices = "\n ++ ".join(
        f"{{ ?x <= {k}; a := *; ?-{k} <= a & a <= {k} + y; }}" for k in range(1, branches + 1)
    )
    return (
        f'ArchiveEntry "wide {branches}"\n Definitions HP ctrl ::= {{ {choices} }}; End.\n'
        " ProgramVariables Real x, y, a, t; End.\n"
        " Problem x >= 0 -> [{ctrl; t := 0; {x' = a, t' = 1 & t <= 1}}*] x >= 0 End.\n"
        "End.\n"
    )


def best(function, repeat: int = 5) -> tuple:
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return min(times), result


def measure(name: str, text: str) -> dict:
    synthesis_s, (mx, synthesis) = best(lambda: monitor_of(text, name))
    compile_s, _ = best(lambda: module_source(compile_text(mx, name + ".mx")))
    return {
        "model": name,
        "synthesis_s": synthesis_s,
        "compile_s": compile_s,
        "qe": synthesis.eliminated_by_z3,
        "bytes": len(text),
    }


def main() -> None:
    rows = [
        measure(path.name, path.read_text("utf-8"))
        for path in sorted((ROOT / "models").glob("*.kyx"))
    ]
    rows += [measure(f"wide controller, {n} branches", wide_controller(n)) for n in BRANCHES]
    lines = [
        "# Synthesis benchmark (`python benchmarks/bench_synthesis.py`)",
        "",
        f"{platform.machine()}; Python {platform.python_version()}; one core; best of 5.",
        "",
        "| model | z3 QE | synthesis | compile (baseline) | synthesis / compile | "
        f"< {TARGET_S:g} s |",
        "|---|---|---|---|---|---|",
    ]
    for row in rows:
        within = "yes" if row["synthesis_s"] < TARGET_S else "NO"
        lines.append(
            f"| {row['model']} | {row['qe']} | {row['synthesis_s'] * 1e3:.1f} ms | "
            f"{row['compile_s'] * 1e3:.1f} ms | "
            f"{row['synthesis_s'] / row['compile_s']:.2f}x | {within} |"
        )
    table = "\n".join(lines) + "\n"
    print(table)
    RESULTS.write_text(table, "utf-8")


if __name__ == "__main__":
    main()
