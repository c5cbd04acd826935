"""The generated sign test can fail (issue 7): a module with one comparison flipped, or one
conjunct dropped, fails it, while the module the compiler wrote passes (generated/). And the
support file its checks live in: written beside every sign test, one per folder, replaced
(saying what that strands) where it is another revision, never over a file dlreward did not
write; a sign test beside a missing or other support file says so instead of running."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from dlreward.cli import main
from dlreward.compiler import compile_file, compile_text
from dlreward.compiler.backends.numba import module_source
from dlreward.compiler.checks.signtest import (
    SUPPORT_NAME,
    recorded_revision,
    sign_test_files,
    support_source,
)

ROOT = Path(__file__).resolve().parents[1]

# In the verdict of formula (1): the first disjunct's `v <= vdes` flipped, and its `a+ <= A`
# dropped. Neither changes Q, so only the check of the verdict against Q and against the exact
# reference can notice.
MUTATIONS = {
    "flipped": ("((_t0 >= 0.0) & (_t1 >= 0.0) &", "((_t0 >= 0.0) & (_t1 <= 0.0) &"),
    "dropped": ("(_t2 >= 0.0) & (_t3 >= 0.0) & (_t4 > 0.0)) |", "(_t2 >= 0.0) & (_t4 > 0.0)) |"),
}


def test_a_mutated_module_fails_its_sign_test(tmp_path):
    compiled = compile_file(ROOT / "models" / "slc.mx")
    source = module_source(compiled)
    for name, (old, new) in MUTATIONS.items():
        family = source.index("def _slc_family(")
        assert source.index(old) > family, name  # the first one is the monitor's own family
        module = tmp_path / f"slc_{name}.py"
        module.write_text(source.replace(old, new, 1), encoding="utf-8")
        test = tmp_path / f"test_slc_{name}.py"
        for path, text in sign_test_files(compiled, module, test).items():
            path.write_text(text, encoding="utf-8")  # both tests share the support file
    result = subprocess.run(
        # the two checks the mutations must fail, not the whole test (each compiles its own)
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "-rf",
            "-k",
            "test_lemma1 or test_solver_states_match_the_exact_reference",
            str(tmp_path),
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        env=dict(os.environ, NUMBA_NUM_THREADS="1"),
    )
    assert result.returncode == 1, result.stdout + result.stderr
    failed = [line for line in result.stdout.splitlines() if line.startswith("FAILED")]
    for name in MUTATIONS:
        caught = [line for line in failed if f"test_slc_{name}.py" in line]
        assert any("test_lemma1" in line for line in caught), (name, failed)
        assert any("test_solver_states_match_the_exact_reference" in line for line in caught), (
            name,
            failed,
        )


def test_solver_states_do_not_depend_on_what_the_process_solved_before():
    # The committed sign tests are compared byte for byte with what `dlreward check` writes,
    # which compiles every model in one process, and a user compiles one model alone. Before
    # each query got its own z3 context, z3's global context carried the terms of earlier
    # queries and water_tank's states changed once etcs_rbc had been solved first.
    from dlreward.compiler.checks.solver import solver_states

    def states(name):
        compiled = compile_file(ROOT / "models" / f"{name}.mx")
        cm = next(iter(compiled.monitors.values()))
        report = solver_states(cm, compiled.model.parameters, compiled.model.tolerance)
        return [(s.values, s.claim, s.purpose) for s in report.states]

    first = states("water_tank")
    states("etcs_rbc")
    assert states("water_tank") == first


def test_a_wide_monitor_gets_one_note_for_the_queries_beyond_the_budget():
    # 100 atoms: the monitor holds, it does not, both with a margin, and each atom tight and
    # just violated make 4 + 2 * 100 = 204 queries, 160 of them asked. One note says so, not
    # one per query.
    from dlreward.compiler import compile_text
    from dlreward.compiler.checks.solver import MAX_QUERIES, solver_states

    names = [f"x{k}" for k in range(100)]
    source = (
        f"state {', '.join(names)};\n"
        f"monitor wide = {' & '.join(f'{n} >= {k}' for k, n in enumerate(names))};\n"
    )
    compiled = compile_text(source, "wide.mx")
    report = solver_states(compiled.monitors["wide"], {}, None)
    assert MAX_QUERIES == 160
    assert len(report.unknown) == 1
    assert report.unknown[0].startswith("44 of 204 solver queries not asked")
    assert len(report.states) <= MAX_QUERIES


# ------------------------------------------------------------- the support file

TINY = "state x, u;\nmonitor m = x >= 0 & u+ <= 1 | u+ = 0;\n"
OTHER = "0" * 16  # a revision no compiler writes (the revision is 16 digits of a sha256)


def run_sign_tests(folder: Path) -> subprocess.CompletedProcess:
    """pytest over `folder` in a process that cannot import dlreward: a sign test needs numpy
    and pytest (and numba, for the module) only."""
    script = (
        "import sys; sys.modules['dlreward'] = None; import pytest; "
        "sys.exit(pytest.main(['-q', '-p', 'no:cacheprovider', '.']))"
    )
    return subprocess.run(
        [sys.executable, "-c", script],
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=600,
        env=dict(os.environ, NUMBA_NUM_THREADS="1"),
    )


def tiny(tmp_path) -> Path:
    source = tmp_path / "tiny.mx"
    source.write_text(TINY, encoding="utf-8")
    return source


def test_compile_writes_a_sign_test_that_runs_in_any_folder(tmp_path, monkeypatch, capsys):
    # module and sign test in folders of their own, neither of them the working directory
    source = tiny(tmp_path)
    module, test = tmp_path / "modules" / "tiny_reward.py", tmp_path / "tests" / "test_tiny.py"
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    assert main(["compile", str(source), "-o", str(module), "--test", str(test)]) == 0
    support = test.parent / SUPPORT_NAME
    assert (
        f"wrote {module} and {test}, which imports its checks from {support}"
        in capsys.readouterr().out
    )
    assert support.read_text(encoding="utf-8") == support_source()
    result = run_sign_tests(test.parent)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "passed" in result.stdout


def test_a_sign_test_says_what_is_wrong_with_its_support_file(tmp_path):
    compiled = compile_text(TINY, "tiny.mx")
    module, test = tmp_path / "tiny_reward.py", tmp_path / "test_tiny.py"
    files = {module: module_source(compiled), **sign_test_files(compiled, module, test)}
    for path, text in files.items():
        path.write_text(text, encoding="utf-8")
    support = tmp_path / SUPPORT_NAME
    revision = recorded_revision(files[support])
    assert recorded_revision(files[test]) == revision and len(revision) == 16
    support.unlink()
    result = run_sign_tests(tmp_path)
    assert result.returncode != 0
    assert f"{support} is missing: it holds the checks of test_tiny.py" in result.stdout
    support.write_text(files[support].replace(revision, OTHER), encoding="utf-8")
    result = run_sign_tests(tmp_path)
    assert result.returncode != 0
    assert (
        f"{support} is revision {OTHER} of the sign tests' checks, and test_tiny.py was "
        f"written for revision {revision}: compile its model again" in result.stdout
    )


def test_compile_replaces_another_revision_and_names_the_sign_tests_that_need_it(tmp_path, capsys):
    source = tiny(tmp_path)
    support = tmp_path / SUPPORT_NAME
    new = recorded_revision(support_source())
    support.write_text(support_source().replace(new, OTHER), encoding="utf-8")
    (tmp_path / "test_old.py").write_text(f"_SUPPORT_REVISION = '{OTHER}'\n", encoding="utf-8")
    (tmp_path / "test_alone.py").write_text("# a sign test from before the support file\n")
    argv = [
        "compile",
        str(source),
        "-o",
        str(tmp_path / "tiny_reward.py"),
        "--test",
        str(tmp_path / "test_tiny.py"),
    ]
    assert main(argv) == 0
    assert (
        f"replaced {support}, revision {OTHER}, with revision {new}; test_old.py beside it, "
        f"written for revision {OTHER}, refuse to run until compiled again"
        in capsys.readouterr().out
    )
    assert support.read_text(encoding="utf-8") == support_source()
    before = support.stat()
    assert main(argv) == 0  # the current support file is left as it is
    assert "replaced" not in capsys.readouterr().out
    after = support.stat()
    assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)


def test_compile_never_overwrites_a_file_of_that_name_that_it_did_not_write(tmp_path, capsys):
    source = tiny(tmp_path)
    support = tmp_path / SUPPORT_NAME
    support.write_text("print('my own helper')\n", encoding="utf-8")
    assert (
        main(
            [
                "compile",
                str(source),
                "-o",
                str(tmp_path / "tiny_reward.py"),
                "--test",
                str(tmp_path / "test_tiny.py"),
            ]
        )
        == 1
    )
    assert (
        f"{support} is not a sign test support file that dlreward wrote" in capsys.readouterr().err
    )
    assert support.read_text(encoding="utf-8") == "print('my own helper')\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [SUPPORT_NAME, "tiny.mx"]


@pytest.mark.parametrize(
    "output, test, role",
    [
        (SUPPORT_NAME, "test_tiny.py", "output"),
        (f"elsewhere/{SUPPORT_NAME}", "test_tiny.py", "output"),  # its import name would clash
        ("tiny_reward.py", SUPPORT_NAME, "--test"),
    ],
)
def test_compile_refuses_the_support_file_s_name_for_its_outputs(
    output, test, role, tmp_path, monkeypatch, capsys
):
    tiny(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["compile", "tiny.mx", "-o", output, "--test", test]) == 1
    given = output if role == "output" else test
    assert (
        f"{role} {given}: {SUPPORT_NAME} is the name of the checks every sign test imports"
        in capsys.readouterr().err
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.mx"]


def test_a_failing_check_reads_as_pytest_writes_it(tmp_path):
    # The checks live in the support file, yet pytest rewrites their asserts as it does the
    # sign test's: a failure shows the values, not a bare AssertionError.
    compiled = compile_text(TINY + "scaling C(r) = r;\n", "tiny.mx")
    module, test = tmp_path / "tiny_reward.py", tmp_path / "test_tiny.py"
    files = {module: module_source(compiled), **sign_test_files(compiled, module, test)}
    correct = "    return _C_entry(+r)\n"
    assert files[module].count(correct) == 1
    files[module] = files[module].replace(correct, "    return _C_entry(+r) + 1.0\n")  # C(0) = 1
    for path, text in files.items():
        path.write_text(text, encoding="utf-8")
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "-k",
            "test_def4",
            str(test),
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        env=dict(os.environ, NUMBA_NUM_THREADS="1"),
    )
    assert result.returncode == 1, result.stdout[-3000:]
    assert "E       assert 1.0 == 0.0" in result.stdout
    assert "FAILED test_tiny.py::test_def4[C] - assert 1.0 == 0.0" in result.stdout
