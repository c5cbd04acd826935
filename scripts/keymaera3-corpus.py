"""The KeYmaera 3 corpus run, outside the test suite: every `.key` file under DIR (for example
the `examples/hybrid` folder of a KeYmaera 3 release, extracted with `git archive`) read as
`dlreward monitor` reads it, its controller monitor synthesised; then the counts, and the
refusals grouped by their reason.

    .venv/bin/python scripts/keymaera3-corpus.py DIR [--timeout SECONDS] [--list]

A file is `parsed` when it reads as an entry (and its KeYmaera X archive, `dlreward convert`'s,
reads back as the same entry), `synthesised` when its monitor is made (the same from the
archive); a refusal
is an `MxError` (a positioned message, the way a user sees it); a Python exception anywhere is a
traceback, which must not happen (exit status 1). A problem without any modality is counted as
`not a hybrid model` (first-order arithmetic, KeY's own examples); a file that is no KeYmaera 3
problem file at all (a KeYmaera X archive, a proof) is counted apart. docs/keymaera3.md records
the latest run.
"""

from __future__ import annotations

import argparse
import collections
import re
import signal
import sys
import traceback
from pathlib import Path

from dlreward.compiler.errors import MxError
from dlreward.compiler.language.show import show
from dlreward.compiler.language.traversal import walk
from dlreward.kyx import dl, parse_archive, resolve_entry, synthesise
from dlreward.kyx.archive import archive_text, reads_back
from dlreward.kyx.key3 import is_keymaera3


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout()


def reason(error: MxError) -> str:
    """The message of a refusal without what is particular to one file: its position, the
    names and numbers it quotes."""
    message = error.message.split("\n")[0]
    if message.startswith("syntax error"):  # the token, not the terminals it expected
        return message.split("; expected")[0]
    message = re.sub(r"'[^'\s]*'", "'…'", message)
    message = re.sub(r"\(first at line \d+\)", "(first at line …)", message)
    return message[:160]


def run_one(path: Path, stage: list) -> tuple:
    """(outcome, detail): outcome one of synthesised, refused at parsing, refused at synthesis,
    not a hybrid model, not a KeYmaera 3 file; `stage` gets "parsed" once the file is read."""
    text = path.read_bytes().decode("utf-8", errors="replace")
    try:
        entry = parse_archive(text, str(path))[0]
    except MxError as error:
        if not is_keymaera3(text.lstrip("\ufeff")):
            return "not a KeYmaera 3 file", reason(error)
        return "refused at parsing", reason(error)
    stage.append("parsed")
    converted = archive_text([entry])
    reads_back([entry], converted, lambda text: parse_archive(text, str(path)))
    if not any(isinstance(n, dl.Modality) for n in walk(entry.problem)):
        return "not a hybrid model", "no modality in the problem"
    try:
        monitor = show(synthesise(resolve_entry(entry)).monitor)
    except MxError as error:
        return "refused at synthesis", reason(error)
    again = parse_archive(converted, str(path))[0]
    if show(synthesise(resolve_entry(again)).monitor) != monitor:
        raise AssertionError("the converted archive gives another monitor")
    return "synthesised", ""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", help="a folder of KeYmaera 3 .key files")
    parser.add_argument(
        "--timeout",
        type=int,
        default=120,
        help="seconds per file before it counts as a timeout (default 120)",
    )
    parser.add_argument("--list", action="store_true", help="one line per file")
    args = parser.parse_args(argv)
    files = sorted(Path(args.folder).rglob("*.key"))
    outcomes: collections.Counter[str] = collections.Counter()
    reasons: collections.Counter[tuple[str, str]] = collections.Counter()  # (outcome, detail)
    tracebacks: list[tuple[Path, str]] = []
    parsed = 0
    signal.signal(signal.SIGALRM, _alarm)
    for path in files:
        signal.alarm(args.timeout)
        stage: list = []
        try:
            outcome, detail = run_one(path, stage)
        except _Timeout:
            outcome, detail = "timeout", f"over {args.timeout} s"
        except Exception:  # the corpus run reports what the tests forbid
            outcome, detail = "traceback", traceback.format_exc(limit=-3)
            tracebacks.append((path, detail))
        finally:
            signal.alarm(0)
        parsed += bool(stage)
        outcomes[outcome] += 1
        if outcome.startswith("refused") or outcome == "not a KeYmaera 3 file":
            reasons[(outcome, detail)] += 1
        if args.list:
            print(
                f"{path.relative_to(args.folder)}: {outcome}"
                + (f": {detail.splitlines()[0]}" if detail else ""),
                flush=True,
            )
    print(
        f"\n{len(files)} files; {len(files) - outcomes['not a KeYmaera 3 file']} KeYmaera 3 "
        f"problem files; {parsed} parsed; {outcomes['synthesised']} synthesised a monitor; "
        f"{outcomes['not a hybrid model']} not hybrid models (no modality); "
        f"{outcomes['timeout']} timeouts; {len(tracebacks)} tracebacks"
    )
    for outcome in ("not a KeYmaera 3 file", "refused at parsing", "refused at synthesis"):
        print(f"\n{outcome} ({outcomes[outcome]}):")
        for (kind, text), count in sorted(reasons.items(), key=lambda r: (-r[1], r[0])):
            if kind == outcome:
                print(f"  {count:4d}  {text}")
    for path, detail in tracebacks:
        print(f"\ntraceback in {path}:\n{detail}")
    return 1 if tracebacks else 0


if __name__ == "__main__":
    sys.exit(main())
