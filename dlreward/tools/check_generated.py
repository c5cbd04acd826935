"""`dlreward check`: the committed `generated/` against a fresh compile of `models/`.

Entry point: `check(models, generated, update)`. Under the toolchain the files were made with
(`compiler.toolchain`, recorded in each header) any byte of difference is a stale file. Under
another toolchain a difference may be the toolchain's doing, and then the check says so instead
of calling the file stale:

| what differs | which package can cause it |
|---|---|
| only the toolchain line of the header | any |
| a sign test's solver states (and the exact verdicts and intervals at them) | z3, sympy, mpmath |
| a scaling's Def. 4 status ("proved" or "tested only") | sympy |
| anything in a KeYmaera X model's files (its monitor comes from z3's QE) | z3 |

A difference the versions explain is then put to the proof: the committed sign test runs against
the committed module, and the regenerated sign test against the regenerated module, in a scratch
folder. Both must pass ("its checks pass with either"); anything else fails the check.

The sign tests' support file (`_signtest_support.py`, the checks they all import) is the same
for every model and depends on no package of the toolchain: any difference in it is stale.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..build import write_all
from ..compiler import compile_file, toolchain
from ..compiler.backends.numba import module_source
from ..compiler.checks.signtest import SOLVER_FIELDS, SUPPORT_NAME, support_source, test_source
from ..compiler.errors import MxError
from ..kyx import KYX_SUFFIXES


@dataclass(frozen=True)
class Output:
    """One file `generated/` must hold: what this compiler and toolchain make of `model`."""

    model: Path | None  # None for the support file, which every model's sign test shares
    path: Path
    text: str
    role: str  # "module", "sign test" or "support"

    @property
    def committed(self) -> str | None:
        return self.path.read_text(encoding="utf-8") if self.path.is_file() else None


def generated_stem(model: Path) -> str:
    """`slc.mx` -> `slc`, `slc.kyx` -> `slc_kyx` (a model and its KeYmaera X twin side by side)."""
    return model.stem if model.suffix == ".mx" else f"{model.stem}_{model.suffix[1:]}"


def expected_outputs(models: Path, generated: Path) -> list:
    """Every module and sign test that `generated/` must hold, compiled now, and the sign
    tests' support file."""
    sources = sorted(
        [*models.glob("*.mx"), *(p for s in KYX_SUFFIXES for p in models.glob(f"*{s}"))]
    )
    if not sources:
        raise MxError(f"no .mx or .kyx files in {models}")
    outputs = []
    for model in sources:
        compiled = compile_file(model)
        stem = generated_stem(model)
        module_path = generated / f"{stem}_reward.py"
        test_path = generated / f"test_{stem}_reward.py"
        outputs.append(Output(model, module_path, module_source(compiled), "module"))
        outputs.append(
            Output(model, test_path, test_source(compiled, module_path, test_path), "sign test")
        )
    outputs.append(Output(None, generated / SUPPORT_NAME, support_source(), "support"))
    return outputs


# --- what differs, and who can cause it -----------------------------------------------------------
_SOLVER_LINE = re.compile(r'\s+"(?P<field>\w+)": ')
_DEF4_LINE = re.compile(r"(\s+Def\. 4: .*|.*'def4': .*)")


def _blank(text: str, pattern) -> str:
    return "\n".join("" if pattern(line) else line for line in text.split("\n"))


def _is_solver_line(line: str) -> bool:
    match = _SOLVER_LINE.match(line)
    return bool(match and match["field"] in SOLVER_FIELDS)


def kind_of_difference(output: Output, committed: str) -> str:
    """ "header", "solver states", "proof status", "synthesised monitor" or "other"."""
    if output.role == "support":
        return "other"
    fresh = toolchain.without_header_line(output.text)
    old = toolchain.without_header_line(committed)
    if fresh == old:
        return "header"
    if output.model is not None and output.model.suffix in KYX_SUFFIXES:
        return "synthesised monitor"
    if output.role == "sign test" and (
        _blank(fresh, _is_solver_line) == _blank(old, _is_solver_line)
    ):
        return "solver states"
    if _blank(fresh, _DEF4_LINE.fullmatch) == _blank(old, _DEF4_LINE.fullmatch):
        return "proof status"
    return "other"


CAUSES = {
    "header": set(toolchain.PACKAGES),
    "solver states": set(toolchain.PACKAGES),
    "proof status": {"sympy"},
    "synthesised monitor": {"z3-solver"},
    "other": set(),
}
DESCRIPTIONS = {
    "header": "only the toolchain line differs",
    "solver states": "other solver states",
    "proof status": "another Def. 4 status of a scaling (sympy's proof)",
    "synthesised monitor": "another synthesised monitor (z3's quantifier elimination)",
    "other": "differs beyond what the toolchain explains",
}


@dataclass(frozen=True)
class Difference:
    output: Output
    kind: str  # "missing" or a `kind_of_difference`
    versions: dict  # {package: (made with, this)}

    @property
    def explained(self) -> bool:
        """The toolchain that made the file differs from this one in a package that can cause
        this kind of difference."""
        return bool(CAUSES.get(self.kind, set()) & set(self.versions))


def differences(outputs: list) -> list:
    found = []
    for output in outputs:
        committed = output.committed
        if committed == output.text:
            continue
        if committed is None:
            found.append(Difference(output, "missing", {}))
            continue
        versions = (
            {}
            if output.role == "support"  # made by no package of the toolchain
            else toolchain.differences(toolchain.recorded(committed))
        )
        found.append(Difference(output, kind_of_difference(output, committed), versions))
    return found


# --- the proof: both sign tests pass --------------------------------------------------------------
def _pytest(folder: Path, tests: list) -> dict:
    """{test file name: "" if it passed, else pytest's report}, all run by one pytest."""
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-rf",
            "-p",
            "no:cacheprovider",
            "--import-mode=importlib",
            "-W",
            "ignore",
            *tests,
        ],
        capture_output=True,
        text=True,
        cwd=folder,
    )
    report = (run.stdout + run.stderr)[-4000:]
    if run.returncode == 0:
        return {name: "" for name in tests}
    failed = {
        name
        for name in tests
        if re.search(rf"^(FAILED|ERROR) {re.escape(name)}\b", run.stdout, re.M)
    }
    return {name: report if name in failed or not failed else "" for name in tests}


def sign_tests_pass(committed: tuple, regenerated: tuple) -> tuple:
    """(committed failure, regenerated failure), "" where the sign test passed: each pair
    (test name, module name, module text, test text, support text) run with pytest in a
    scratch folder, the support text as the support file beside the test (None: no support
    file). One module and support file that both share are written once, so numba compiles the
    module once."""
    test_name, module_name = committed[:2]
    with tempfile.TemporaryDirectory(prefix="dlreward-check-") as scratch:
        folders = [Path(scratch) / "committed", Path(scratch) / "regenerated"]
        shared = committed[2] == regenerated[2] and committed[4] == regenerated[4]
        if shared:
            folders[1] = folders[0]
        names = [test_name, test_name if not shared else f"regenerated_{test_name}"]
        for folder, name, (_, _, module_text, test_text, support_text) in zip(
            folders, names, (committed, regenerated), strict=True
        ):
            folder.mkdir(exist_ok=True)
            (folder / module_name).write_text(module_text, encoding="utf-8")
            (folder / name).write_text(test_text, encoding="utf-8")
            if support_text is not None:
                (folder / SUPPORT_NAME).write_text(support_text, encoding="utf-8")
        if shared:
            results = _pytest(folders[0], names)
            return results[names[0]], results[names[1]]
        return (
            _pytest(folders[0], [names[0]])[names[0]],
            _pytest(folders[1], [names[1]])[names[1]],
        )


def _pairs_to_run(found: list, outputs: list) -> list:
    """(model, committed pair, regenerated pair) of (test name, module name, module text,
    test text, support text) for every model with a difference beyond the header line."""
    support = next(o for o in outputs if o.role == "support")
    runs = []
    for model in dict.fromkeys(
        d.output.model for d in found if d.kind != "header" and d.output.model is not None
    ):
        module, test = (
            next(o for o in outputs if o.model == model and o.role == role)
            for role in ("module", "sign test")
        )
        names = (test.path.name, module.path.name)
        runs.append(
            (
                model,
                (*names, module.committed, test.committed, support.committed),
                (*names, module.text, test.text, support.text),
            )
        )
    return runs


# --- the command ---------------------------------------------------------------------------------
def check(models: Path, generated: Path, update: bool = False, out=print, err=None) -> int:
    """0 if `generated/` is what this compiler makes of `models/` (or differs only where another
    toolchain explains it and both sign tests pass), else 1. `update` rewrites what differs."""
    err = err or (lambda text: print(text, file=sys.stderr))
    outputs = expected_outputs(Path(models), Path(generated))
    found = differences(outputs)
    if update:
        if found:
            write_all({d.output.path: d.output.text for d in found})
        count = len({o.model for o in outputs if o.model is not None})
        out(
            f"{count} model(s), generated/ "
            + (
                "updated: " + ", ".join(str(d.output.path) for d in found)
                if found
                else "up to date"
            )
        )
        return 0
    models_count = len({o.model for o in outputs if o.model is not None})
    if not found:
        out(f"{models_count} model(s), generated/ up to date")
        return 0
    stale = [d for d in found if not d.explained]
    explained = [d for d in found if d.explained]
    status = 0
    if explained:
        status = _report_toolchain(explained, outputs, out, err)
    for difference in stale:
        reason = (
            "missing"
            if difference.kind == "missing"
            else "out of date"
            if not difference.versions
            else f"out of date ({DESCRIPTIONS[difference.kind]})"
        )
        err(f"{reason}: {difference.output.path}")
    if stale:
        err("run `dlreward check --update` and commit generated/")
        return 1
    return status


def _report_toolchain(explained: list, outputs: list, out, err) -> int:
    versions = {}
    for difference in explained:
        versions.update(difference.versions)
    this = ", ".join(f"{package} {now}" for package, (_, now) in versions.items())
    if all(made == "unrecorded" for made, _ in versions.values()):
        out(f"generated/ does not record the toolchain it was made with; this is {this}:")
    else:
        said = ", ".join(f"{package} {made}" for package, (made, _) in versions.items())
        out(f"generated/ was made with {said}; this is {this}:")
    verdicts = {}
    for model, committed, regenerated in _pairs_to_run(explained, outputs):
        results = sign_tests_pass(committed, regenerated)
        failures = [
            (which, failure)
            for which, failure in zip(
                ("committed files", "regenerated files"), results, strict=True
            )
            if failure
        ]
        verdicts[model] = (
            "its checks pass with either"
            if not failures
            else "its checks FAIL with the " + " and the ".join(w for w, _ in failures)
        )
        for _, failure in failures:
            err(failure)
    headers = [d for d in explained if d.kind == "header"]
    for difference in explained:
        if difference.kind != "header":
            out(
                f"  {difference.output.path}: {DESCRIPTIONS[difference.kind]}; "
                f"{verdicts[difference.output.model]}"
            )
    if headers:
        out(f"  {len(headers)} other file(s): {DESCRIPTIONS['header']}")
    out(
        "the files are current for the toolchain they record; `bash scripts/lock.sh` adopts "
        "a new one (lock and generated/ in one commit)"
    )
    return 1 if any("FAIL" in verdict for verdict in verdicts.values()) else 0
