"""The KeYmaera X corpus run: every `.kyx`/`.key` file of a KeYmaera X checkout, read, monitored,
compiled and sign-tested as a user would.

`python -m dlreward.tools.corpus PATH [--sign-tests] [--markdown FILE]` (what
`scripts/keymaerax-corpus.sh` runs): one row per archive entry with the file, the problem's
shape (`loop`: `A -> [{ctrl; plant}*]S`, also after an initialisation; `spec`: a controller
monitor specification `A -> <ctrl>P`; `model-spec`: a model monitor specification `A ->
<ctrl; plant>P`, synthesised as a model monitor; `program`: `A -> [α]S` without a loop;
`other`), and how
far it got: parsed, synthesised, compiled, sign test passed, or the positioned refusal that
stopped it. A Python exception anywhere is reported as a traceback, which the targets forbid.
Then the totals. With `--sign-tests` each compiled monitor's generated sign test runs in a
fresh `pytest` process (timeout `--timeout` seconds).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from ..build import write_all
from ..compiler import compile_text
from ..compiler.backends.numba import module_source
from ..compiler.checks.signtest import sign_test_files
from ..compiler.errors import MxError
from ..compiler.language import ast
from ..compiler.language.traversal import walk
from ..kyx import dl
from ..kyx.elaborate import resolve_entry
from ..kyx.reader import parse_file
from ..kyx.synthesis import synthesise

# KeYmaera X's own negative parser tests (examples/dev/t/parsing/negative): KeYmaera X rejects
# them, except UndeclaredVariables.key, which its test suite notes it does not catch yet.
NEGATIVE = "examples/dev/t/parsing/negative/"
ACCEPTED_NEGATIVE = ("UndeclaredVariables.key",)


@dataclass
class Row:
    file: str
    entry: str = ""
    shape: str = ""
    parsed: bool = False
    synthesised: bool = False
    compiled: bool = False
    signtest: str = ""  # "passed", "failed", "timeout", "" (not run)
    constant: str = ""  # "true" or "false" for a monitor that reads no state (tests nothing)
    refusal: str = ""
    traceback: bool = False
    seconds: float = 0.0
    sign_seconds: float = 0.0
    notes: list = field(default_factory=list)


def shape_of(problem) -> str:
    goal = problem
    while isinstance(goal, ast.Implies):
        goal = goal.right
    if isinstance(goal, dl.Modality) and any(isinstance(n, dl.Game) for n in walk(goal)):
        return "game"  # a hybrid game or an exercise with blanks
    if isinstance(goal, dl.Modality) and goal.kind == "diamond":
        # <ctrl; plant>P lets time pass: ModelPlex's model monitor specification
        plant = any(isinstance(n, dl.ODE) for n in walk(goal))
        return "model-spec" if plant else "spec"
    if isinstance(goal, dl.Modality) and goal.kind == "box":
        program = goal.program
        statements = dl.statements(program) if isinstance(program, dl.Compose) else [program]
        return "loop" if isinstance(statements[-1], dl.Loop) else "program"
    return "other"


def _first_line(error: Exception, path: str) -> str:
    text = str(error).split("\n")[0]
    return text.replace(path, Path(path).name, 1)


_SEEN: dict = {}  # sha256 of (file text, entry) -> the row that ran its sign test


def run_file(path: Path, root: Path, sign_tests: bool, timeout: int, work: Path) -> list:
    relative = str(path.relative_to(root))
    started = time.perf_counter()
    try:
        text = path.read_text(encoding="utf-8")
        archive = parse_file(text, str(path))
    except MxError as error:
        return [
            Row(
                relative,
                refusal="syntax: " + _first_line(error, str(path)),
                seconds=time.perf_counter() - started,
            )
        ]
    except Exception as error:  # a bug: reported, never hidden
        return [
            Row(
                relative,
                refusal="TRACEBACK " + repr(error),
                traceback=True,
                notes=[traceback.format_exc()],
            )
        ]
    if not archive.entries:
        return [
            Row(
                relative,
                parsed=True,
                shape="package",
                refusal=f"a definitions package ({archive.package}), no problem",
            )
        ]
    rows = []
    for entry in archive.entries:
        row = Row(relative, entry.name, parsed=True)
        rows.append(row)
        begin = time.perf_counter()
        try:
            row.shape = shape_of(entry.problem) if entry.problem is not None else "none"
            # a specification whose plant evolves is a model monitor's (model_monitor.py)
            kind = "model" if row.shape == "model-spec" else "controller"
            synthesise(resolve_entry(entry), kind=kind)
            row.synthesised = True
            entry_name = entry.name if len(archive.entries) > 1 else None
            compiled = compile_text(text, str(path), entry=entry_name, kind=kind)
            row.compiled = True
            formula = next(iter(compiled.monitors.values())).monitor.formula
            if isinstance(formula, ast.Truth):
                row.constant = str(formula.value).lower()
                row.notes.append(f"the monitor is {row.constant}: its sign test tests nothing")
            if sign_tests:
                key = hashlib.sha256((text + "\0" + entry.name).encode()).hexdigest()
                if key in _SEEN:  # the same model in another folder (main and test resources)
                    first = _SEEN[key]
                    row.signtest, row.sign_seconds = first.signtest, 0.0
                    row.notes.append(f"the same model as {first.file}")
                else:
                    row.signtest, row.sign_seconds, note = _sign_test(
                        compiled, work, timeout, len(rows)
                    )
                    _SEEN[key] = row
                    if note:
                        row.notes.append(note)
        except MxError as error:
            row.refusal = _first_line(error, str(path))
        except Exception as error:
            row.refusal = "TRACEBACK " + repr(error)
            row.traceback = True
            row.notes.append(traceback.format_exc())
        row.seconds = time.perf_counter() - begin
    return rows


def _sign_test(compiled, work: Path, timeout: int, index: int) -> tuple:
    stem = f"m{abs(hash((compiled.source_name, index))) % 10**8}"
    module_path = work / f"{stem}_reward.py"
    test_path = work / f"test_{stem}_reward.py"
    write_all(
        {module_path: module_source(compiled), **sign_test_files(compiled, module_path, test_path)}
    )
    started = time.perf_counter()
    environment = dict(os.environ, NUMBA_NUM_THREADS="1", NUMBA_CACHE_DIR=str(work / "cache"))
    try:
        done = subprocess.run(
            [
                sys.executable,
                "-m",
                "pytest",
                "-q",
                "-p",
                "no:xdist",
                "-p",
                "no:cacheprovider",
                "-x",
                str(test_path),
            ],
            cwd=work,
            capture_output=True,
            text=True,
            timeout=timeout,
            env=environment,
        )
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - started, f"over {timeout} s"
    seconds = time.perf_counter() - started
    if done.returncode == 0:
        return "passed", seconds, ""
    tail = [line for line in done.stdout.splitlines() if line.startswith(("E ", "FAILED"))]
    return "failed", seconds, " / ".join(tail[:3])[:400]


def corpus_files(root: Path) -> list:
    return sorted(p for p in root.rglob("*") if p.suffix in (".kyx", ".key") and p.is_file())


def totals(rows: list) -> dict:
    files: dict[str, list] = {}
    for row in rows:
        files.setdefault(row.file, []).append(row)
    negative = [f for f in files if NEGATIVE in f and not f.endswith(ACCEPTED_NEGATIVE)]
    negative_refused = [f for f in negative if not files[f][0].compiled]
    parsed_files = [f for f, rs in files.items() if rs[0].parsed]
    entries = [r for r in rows if r.parsed and r.shape != "package"]
    by_shape = {}
    for shape in ("loop", "spec", "model-spec", "program", "game", "other"):
        chosen = [r for r in entries if r.shape == shape]
        by_shape[shape] = dict(
            entries=len(chosen),
            synthesised=sum(r.synthesised for r in chosen),
            compiled=sum(r.compiled for r in chosen),
            passed=sum(r.signtest == "passed" for r in chosen),
            vacuous=sum(r.signtest == "passed" and bool(r.constant) for r in chosen),
            failed=sum(r.signtest in ("failed", "timeout") for r in chosen),
        )
    return dict(
        files=len(files),
        parsed=len(parsed_files),
        negative=negative,
        negative_refused=negative_refused,
        rejected=[f for f in files if not files[f][0].parsed],
        entries=len(entries),
        shapes=by_shape,
        tracebacks=sum(r.traceback for r in rows),
        sign_seconds=max([r.sign_seconds for r in rows] or [0.0]),
    )


def markdown(rows: list, summary: dict) -> str:
    lines = [
        "| file | entry | shape | parsed | synthesised | compiled | sign test | refusal or note |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        mark = {True: "yes", False: ""}
        # a refusal, or what a passed sign test did not test (a true/false monitor)
        note = "a Python traceback" if row.traceback else "; ".join(row.notes)
        refusal = (row.refusal or note).replace("\n", " ").replace("|", "\\|")
        lines.append(
            f"| {row.file} | {row.entry.replace('|', '/')} | {row.shape} | "
            f"{mark[row.parsed]} | {mark[row.synthesised]} | {mark[row.compiled]} | "
            f"{row.signtest}{f' ({row.sign_seconds:.0f} s)' if row.signtest else ''} "
            f"| {refusal} |"
        )
    return "\n".join(lines) + "\n"


def summary_text(summary: dict) -> str:
    lines = [
        f"files: {summary['files']}, parsed: {summary['parsed']}; not parsed: "
        f"{len(summary['rejected'])}; KeYmaera X's negative parser tests: "
        f"{len(summary['negative'])}, refused with a position: "
        f"{len(summary['negative_refused'])}",
        f"entries: {summary['entries']}; tracebacks: {summary['tracebacks']}",
    ]
    for shape, counts in summary["shapes"].items():
        if counts["entries"]:
            share = 100 * counts["synthesised"] / counts["entries"]
            lines.append(
                f"  {shape:8s} {counts['entries']:4d} entries, {counts['synthesised']:4d} "
                f"synthesised ({share:.0f}%), {counts['compiled']:4d} compiled, "
                f"{counts['passed']:4d} sign tests passed"
                + (
                    f" ({counts['vacuous']} on a true/false monitor, testing nothing)"
                    if counts["vacuous"]
                    else ""
                )
                + f", {counts['failed']:4d} failed"
            )
    if summary["sign_seconds"]:
        lines.append(f"longest sign test: {summary['sign_seconds']:.0f} s")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="keymaerax-corpus", description=__doc__.split("\n\n")[0])
    parser.add_argument("path", type=Path, help="a checkout or extraction of KeYmaera X")
    parser.add_argument(
        "--sign-tests",
        action="store_true",
        help="also run each compiled monitor's generated sign test",
    )
    parser.add_argument("--timeout", type=int, default=300, help="seconds per sign test")
    parser.add_argument("--markdown", type=Path, help="write the per-entry table here")
    parser.add_argument("--only", help="files whose path contains this text")
    args = parser.parse_args(argv)
    if not args.path.is_dir():
        print(f"error: {args.path} is not a folder", file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory(prefix="dlreward-corpus-") as folder:
        for path in corpus_files(args.path):
            if args.only and args.only not in str(path):
                continue
            for row in run_file(path, args.path, args.sign_tests, args.timeout, Path(folder)):
                rows.append(row)
                status = (
                    "sign test " + row.signtest
                    if row.signtest
                    else "compiled"
                    if row.compiled
                    else "synthesised"
                    if row.synthesised
                    else "parsed"
                    if row.parsed
                    else "not parsed"
                )
                print(
                    f"{row.file} [{row.entry}] {row.shape}: {status}"
                    + (f" ({row.sign_seconds:.0f} s)" if row.sign_seconds else "")
                    + (f" -- {row.refusal}" if row.refusal else "")
                    + (f" -- {row.notes[0][:300]}" if row.notes and not row.traceback else ""),
                    flush=True,
                )
                if row.traceback:
                    print(row.notes[0], file=sys.stderr)
    summary = totals(rows)
    print()
    print(summary_text(summary))
    if args.markdown:
        args.markdown.write_text(
            markdown(rows, summary) + "\n" + summary_text(summary) + "\n", encoding="utf-8"
        )
    return 1 if summary["tracebacks"] else 0


if __name__ == "__main__":
    sys.exit(main())
