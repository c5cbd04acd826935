"""The generated sign test can fail (issue 7): a module with one comparison flipped, or one
conjunct dropped, fails it, while the module the compiler wrote passes (generated/)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from dlreward.compiler import compile_file
from dlreward.compiler.emit import module_source
from dlreward.compiler.signtest import sign_test_files

ROOT = Path(__file__).resolve().parents[1]

# In the verdict of formula (1): the first disjunct's `v <= vdes` flipped, and its `a+ <= A`
# dropped. Neither changes Q, so only the check of the verdict against Q and against the exact
# reference can notice.
MUTATIONS = {
    "flipped": ("(_t0 >= 0.0 and _t1 >= 0.0 and", "(_t0 >= 0.0 and _t1 <= 0.0 and"),
    "dropped": ("_t2 >= 0.0 and _t3 >= 0.0 and _t4 > 0.0) or", "_t2 >= 0.0 and _t4 > 0.0) or"),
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
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rf", "-k",
         "test_lemma1 or test_solver_states_match_the_exact_reference", str(tmp_path)],
        cwd=tmp_path, capture_output=True, text=True, timeout=600,
        env=dict(os.environ, NUMBA_NUM_THREADS="1"))
    assert result.returncode == 1, result.stdout + result.stderr
    failed = [line for line in result.stdout.splitlines() if line.startswith("FAILED")]
    for name in MUTATIONS:
        caught = [line for line in failed if f"test_slc_{name}.py" in line]
        assert any("test_lemma1" in line for line in caught), (name, failed)
        assert any("test_solver_states_match_the_exact_reference" in line for line in caught), (
            name, failed)


def test_solver_states_do_not_depend_on_what_the_process_solved_before():
    # The committed sign tests are compared byte for byte with what `dlreward check` writes,
    # which compiles every model in one process, and a user compiles one model alone. Before
    # each query got its own z3 context, z3's global context carried the terms of earlier
    # queries and water_tank's states changed once etcs_rbc had been solved first.
    from dlreward.compiler.solver import solver_states

    def states(name):
        compiled = compile_file(ROOT / "models" / f"{name}.mx")
        cm = next(iter(compiled.monitors.values()))
        report = solver_states(cm, compiled.model.parameters, compiled.model.tolerance)
        return [(s.values, s.claim, s.purpose) for s in report.states]

    first = states("water_tank")
    states("etcs_rbc")
    assert states("water_tank") == first


def test_a_wide_monitor_gets_one_note_for_the_queries_beyond_the_budget():
    # 100 atoms: the monitor holds, it does not, and each atom tight and just violated make
    # 2 + 2 * 100 = 202 queries, 160 of them asked. One note says so, not one per query.
    from dlreward.compiler import compile_text
    from dlreward.compiler.solver import MAX_QUERIES, solver_states

    names = [f"x{k}" for k in range(100)]
    source = (f"state {', '.join(names)};\n"
              f"monitor wide = {' & '.join(f'{n} >= {k}' for k, n in enumerate(names))};\n")
    compiled = compile_text(source, "wide.mx")
    report = solver_states(compiled.monitors["wide"], {}, None)
    assert MAX_QUERIES == 160
    assert len(report.unknown) == 1
    assert report.unknown[0].startswith("42 of 202 solver queries not asked")
    assert len(report.states) <= MAX_QUERIES
