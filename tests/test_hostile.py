"""Hostile and large inputs (issue 11): no injection, no broken module, no crash, same bytes.

One test per class of defect the fuzz found, each with the issue's minimal reproducer and,
where the class is wider than the example, a second member of it.
"""

from __future__ import annotations

import math
import os
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

import dlreward
from dlreward import build
from dlreward.cli import main
from dlreward.compiler import compile_text
from dlreward.compiler.backends.numba import module_source
from dlreward.compiler.checks.signtest import test_source as sign_test_source
from dlreward.compiler.errors import MxError

ROOT = Path(__file__).resolve().parents[1]
SIMPLE = "state x;\nmonitor m = x > 0;\n"


def user_error(source: str, filename: str = "f.mx") -> str:
    with pytest.raises(MxError) as caught:
        module_source(compile_text(source, filename))
    return str(caught.value)


# ------------------------------------------------------------------- code injection


@pytest.mark.parametrize(
    "name",
    [
        'evil\nopen("PWNED", "w")\n#.mx',
        'd"""+open("PWNED","w").name+"""x.mx',
        "a\rprint('PWNED')\r.mx",
        "b\u2028__import__('os')\u2029.mx",
        "c'''\\\"\"\"\\.mx",
    ],
)
def test_a_file_name_is_data_in_the_module_and_the_sign_test(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    compiled = compile_text(SIMPLE, name)
    module_text = module_source(compiled)
    test_text = sign_test_source(compiled, tmp_path / "m_reward.py", tmp_path / "test_m.py")
    for text in (module_text, test_text):
        compile(text, "generated", "exec")  # valid Python
        header = text.splitlines()[:3]  # the header is three comments, the name inside the first
        assert header[1].startswith("# Toolchain: ") and header[2].startswith("# Do not edit")
    module = dlreward.compile_source(SIMPLE, name)
    assert module.SOURCE == Path(name).name
    assert module.m_verdict(1.0) is True
    assert not (tmp_path / "PWNED").exists()


def test_a_file_name_through_the_command_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    source = tmp_path / 'evil\nopen("PWNED", "w")\n#.mx'
    source.write_text(SIMPLE, encoding="utf-8")
    assert main(["compile", str(source), "-o", "out.py", "--test", "test_out.py"]) == 0
    assert main(["eval", str(source), "--at", "x=1"]) == 0
    build.import_path(tmp_path / "out.py")
    assert not (tmp_path / "PWNED").exists()


@pytest.mark.parametrize(
    "declaration, fragment",
    [
        ("safety m_robustness = Q(m);", "generates the name m_robustness, which monitor 'm'"),
        (
            "reward m_verdict_batch = logical_constraint(Q(m));",
            "generates the name m_verdict_batch",
        ),
        (
            "reward MONITORS = logical_constraint(Q(m));",
            "would replace the generated table MONITORS",
        ),
        ("safety PARAMETERS = Q(m);", "would replace the generated table PARAMETERS"),
        ("safety SOURCE = Q(m);", "would replace the generated table SOURCE"),
        ("reward TOLERANCE = potential_shaping(Q(m));", "would replace the generated table"),
        ("scaling m_ATOMS(r) = r;", "generates the name m_ATOMS"),
    ],
)
def test_declared_names_cannot_replace_generated_ones(declaration, fragment):
    message = user_error(SIMPLE + declaration)
    assert fragment in message and "f.mx:3:" in message


@pytest.mark.parametrize(
    "target, fragment",
    [
        ("/etc/hostname", "only .mx files (and KeYmaera X models: .kyx, .key) can be imported"),
        ("/etc/passwd.mx", "relative to the importing file"),
        ("../outside.mx", "relative to the importing file"),
        ("sub/../../outside.mx", "relative to the importing file"),
    ],
)
def test_imports_stay_inside_the_importing_folder(target, fragment, tmp_path):
    (tmp_path / "outside.mx").write_text("param secret = 1;\n", encoding="utf-8")
    folder = tmp_path / "project"
    folder.mkdir()
    main_file = folder / "main.mx"
    main_file.write_text(f'import "{target}";\n' + SIMPLE, encoding="utf-8")
    with pytest.raises(MxError) as caught:
        dlreward.load(main_file)
    assert fragment in str(caught.value) and "main.mx:1:8" in str(caught.value)
    assert "secret" not in str(caught.value)


def test_a_symbolic_link_out_of_the_folder_is_refused(tmp_path):
    (tmp_path / "outside.mx").write_text("param secret = 1;\n", encoding="utf-8")
    folder = tmp_path / "project"
    folder.mkdir()
    (folder / "link.mx").symlink_to(tmp_path / "outside.mx")
    (folder / "main.mx").write_text('import "link.mx";\n' + SIMPLE, encoding="utf-8")
    with pytest.raises(MxError, match="leads outside"):
        dlreward.load(folder / "main.mx")
    (folder / "lib").mkdir()
    (folder / "lib" / "ok.mx").write_text("param fine = 2;\n", encoding="utf-8")
    (folder / "main.mx").write_text('import "lib/ok.mx";\n' + SIMPLE, encoding="utf-8")
    assert dlreward.load(folder / "main.mx").PARAMETERS == {"fine": 2.0}


def test_the_shipped_library_still_imports():
    module = dlreward.compile_source(
        'import "scalings.mx";\n' + SIMPLE + "safety s = strong_penalty(Q(m));\n", "lib.mx"
    )
    assert module.s(-2.0) == -8.0


# ---------------------------------------------- compiled but broken: every module imports


@pytest.mark.parametrize(
    "source, call, expected",
    [
        ("param A = 1;\nmonitor m = A > 0;\n", lambda m: m.m_robustness(), 1.0),
        (
            "param A = 1;\nmonitor m = A > 0;\n",
            lambda m: m.m_robustness_batch(size=3).tolist(),
            [1.0, 1.0, 1.0],
        ),
        (SIMPLE + "scaling C(s) = s^3;\nsafety q = C(Q(m));\n", lambda m: m.q(2.0), 8.0),
        ("state x;\nmonitor m = x^1e20 > 0;\n", lambda m: m.m_robustness(1.0), 1.0),
        (
            "state goal_reward;\nmonitor m = goal_reward > 0;\n"
            "reward R = logical_constraint(Q(m), delta = 1);\n",
            lambda m: m.R(1.0, -0.5),
            -0.5,
        ),
        ("monitor m = true;\n", lambda m: m.m_verdict_batch(size=2).tolist(), [True, True]),
        ("monitor m = !true;\n", lambda m: m.m_robustness(), -math.inf),
    ],
)
def test_modules_that_used_to_break_now_import_and_work(source, call, expected):
    assert call(dlreward.compile_source(source, "broken.mx")) == expected


def test_post_state_spelled_two_ways_is_one_variable_or_a_clear_error():
    both = dlreward.compile_source("state v;\nmonitor m = v+ > 0 & vpost < 2;\n", "post.mx")
    assert both.MONITORS["m"]["arguments"] == ("vpost",)
    message = user_error("state v, vpost;\nmonitor m = v+ > vpost;\n")
    assert "state variable 'vpost' is also how KeYmaera X writes the post-state of 'v'" in message


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_parameter_overrides_are_user_errors(value, tmp_path, capsys):
    source = tmp_path / "p.mx"
    source.write_text("param A = 1;\n" + SIMPLE, encoding="utf-8")
    assert (
        main(["compile", str(source), "-o", str(tmp_path / "o.py"), "--param", f"A={value}"]) == 1
    )
    assert "is not a finite number" in capsys.readouterr().err
    assert not (tmp_path / "o.py").exists()


def test_no_infinite_reward_reaches_an_agent():
    module = dlreward.compile_source(
        SIMPLE.replace("x > 0", "x > 0 & false")
        + "reward R = logical_constraint(Q(m), delta = 1);\n",
        "false.mx",
    )
    assert module.m_robustness(1.0) == -math.inf  # Q(false) = -inf is Def. 2
    with pytest.raises(ValueError, match="R: the reward is infinite"):
        module.R(1.0, 0.0)
    with pytest.raises(ValueError, match="R_batch: row 0: R: the reward is infinite"):
        module.R_batch([1.0, 2.0], [0.0, 0.0])


def test_potential_shaping_with_gamma_0_on_an_infinite_potential_raises():
    module = dlreward.compile_source(
        "state x;\nmonitor m = x > 0 | true;\nreward P = potential_shaping(Q(m), gamma = 0);\n",
        "pbrs0.mx",
    )
    with pytest.raises(ValueError, match="P: the "):
        module.P(1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="P_batch: row 0"):
        module.P_batch([1.0], [0.0], [0.0])


# ------------------------------------------------------------------ crashes and hangs


@pytest.mark.parametrize(
    "shape", ["and", "or", "plus", "minus", "neg", "not", "tower", "parens", "nested"]
)
def test_deep_inputs_compile(shape):
    n = 2000
    body = {
        "and": " & ".join(f"x > {i}" for i in range(n)),
        "or": " | ".join(f"x < {i}" for i in range(n)),
        "plus": " + ".join("x" for _ in range(n)) + " > 0",
        "minus": " - ".join("x" for _ in range(n)) + " < 1",
        "neg": "-" * n + "x > -1",
        "not": "!" * n + "(x > 0)",
        "tower": "^".join(["x"] * n) + " > 0",
        "parens": "(" * n + "x" + ")" * n + " > 0",
        "nested": "(x > 0 & (y > 0 | " * (n // 4) + "x > y" + "))" * (n // 4),
    }[shape]
    source = f"state x, y;\nmonitor m = {body};\n"
    module_source(compile_text(source, "deep.mx"))


CHAINS = {  # 10^4 atoms, summands or arguments in a row
    "and": " & ".join(f"x > {i}" for i in range(10_000)),
    "or": " | ".join(f"x < {i}" for i in range(10_000)),
    "plus": "x" + "".join(f" + {i}*y" for i in range(10_000)) + " > 0",
    "min": "min(" + ", ".join(f"x - {i}" for i in range(10_000)) + ") > y",
}


@pytest.mark.parametrize(
    "shape, target", [(shape, "numba") for shape in CHAINS] + [("and", "jax"), ("or", "torch")]
)
def test_chains_of_ten_thousand_compile_in_every_target(shape, target):
    """CPython compiles `a & b & ...` as a left-nested tree: 3,000 operands in a row raised
    RecursionError in the compiler's own check of the module. The generated code groups long
    `&` and `|` chains (any grouping gives the same bool) and takes a temporary every few
    levels of a sum, whose order of evaluation it keeps."""
    from dlreward.build import module_source as target_source

    source = f"state x, y;\nmonitor m = {CHAINS[shape]};\n"
    text = target_source(compile_text(source, f"{shape}.mx"), target)
    compile(text, f"{shape}_{target}.py", "exec")


def test_ten_thousand_atoms_compile_without_the_jit():
    atoms = [f"x{i % 20} - {i + 1}*x{(7 * i + 3) % 20} >= {i % 11}" for i in range(10_000)]
    groups = [" & ".join(atoms[k : k + 10]) for k in range(0, len(atoms), 10)]
    source = (
        "state "
        + ", ".join(f"x{i}" for i in range(20))
        + ";\nmonitor m = "
        + " | ".join(groups)
        + ";\n"
    )
    started = time.perf_counter()
    text = module_source(compile_text(source, "wide.mx"))
    assert "_t9999" in text  # every atom is there (timing is the benchmark's business)
    assert time.perf_counter() - started < 120  # a hang guard, not a speed target


@pytest.mark.parametrize(
    "source, fragment",
    [
        (SIMPLE + "scaling C(r) = r + x;\n", "may use only its argument 'r'"),
        ("param A = (-2)^1e400;\n", "the number 1e400 is too large"),
        ("state x;\nmonitor m = x^1e" + "1" * 4300 + " > 0;\n", "is too large for a 64-bit float"),
        ("state x;\nmonitor m = x > 1e-400;\n", "is too small for a 64-bit float"),
        ("state x;\nmonitor m = x^1e1000000000 > 0;\n", "is too large for a 64-bit float"),
        (SIMPLE + "scaling C(r) = r * 2^1e20;\n", "breaks Def. 4: C(0) = nan"),
        ("state x;\nmonitor m = x > 0." + "1" * 5000 + ";\n", None),
    ],
)
def test_former_crashes_and_hangs_are_user_errors_or_compile(source, fragment):
    started = time.perf_counter()
    if fragment is None:
        module_source(compile_text(source, "f.mx"))
    else:
        assert fragment in user_error(source)
    assert time.perf_counter() - started < 60


def test_obligation_overflow_and_a_huge_exponent_under_test(tmp_path):
    compile_text(SIMPLE + "scaling C(r) = r^(1/3) if r^(1/3) > 1e308, r otherwise;\n")
    source = tmp_path / "big.mx"
    source.write_text("state x;\nmonitor m = x^1e20 > 0;\n", encoding="utf-8")
    started = time.perf_counter()
    assert (
        main(
            ["compile", str(source), "-o", str(tmp_path / "o.py"), "--test", str(tmp_path / "t.py")]
        )
        == 0
    )
    assert time.perf_counter() - started < 60


def test_lone_surrogates_are_data(tmp_path):
    text = "state x; // \ud800 in a comment\nmonitor m = x /* \udfff */ > 0;\n"
    module = dlreward.compile_source(text, "surrogate.mx")
    assert module.m_ATOMS == ("x /* \udfff */ > 0",)
    message = user_error("state x; // \ud800\nmonitor m = y > 0;\n")
    assert "undefined symbol 'y'" in message


def test_unreadable_and_non_utf8_imports_are_positioned_errors(tmp_path, monkeypatch):
    (tmp_path / "latin.mx").write_bytes(b"param caf\xe9 = 1;\n")
    (tmp_path / "main.mx").write_text(
        'state x;\nimport "latin.mx";\nmonitor m = x > 0;\n', encoding="utf-8"
    )
    with pytest.raises(MxError, match=r"main.mx:2:8: error: 'latin.mx' is not UTF-8"):
        dlreward.load(tmp_path / "main.mx")
    (tmp_path / "locked.mx").write_text("param a = 1;\n", encoding="utf-8")
    (tmp_path / "main.mx").write_text('import "locked.mx";\n' + SIMPLE, encoding="utf-8")
    original = Path.read_bytes

    def refuse(path):
        if path.name == "locked.mx":
            raise PermissionError(13, "Permission denied", str(path))
        return original(path)

    monkeypatch.setattr(Path, "read_bytes", refuse)
    with pytest.raises(
        MxError,
        match=r"main.mx:1:8: error: cannot read 'locked.mx': "
        "Permission denied",
    ):
        compile_text((tmp_path / "main.mx").read_text(), str(tmp_path / "main.mx"))


# -------------------------------------------------------------------- numbers at run time


@pytest.mark.parametrize(
    "source, arguments, fragment",
    [
        ("state a;\nmonitor m = a^(-1) > 0;\n", (0.0,), "atom 0"),
        ("state x;\nmonitor m = 1/x > -1;\n", (math.inf,), "argument x"),
        ("state x;\nmonitor m = min(x, 1) > 0;\n", (math.inf,), "argument x"),
        ("state x;\nmonitor m = x^0 > 0;\n", (math.nan,), "argument x"),
        ("state x, y;\nmonitor m = min(1/(x - y), 2) > 0;\n", (1.0, 1.0), "is NaN or infinite"),
        ("state x;\nmonitor m = max(x^(1/2), -1) > -2;\n", (-1.0,), "is NaN or infinite"),
    ],
)
def test_non_finite_values_are_the_module_s_value_error(source, arguments, fragment):
    module = dlreward.compile_source(source, "numbers.mx")
    with pytest.raises(ValueError, match=fragment):
        module.m_robustness(*arguments)
    assert not module.m_defined(*arguments)


# ---------------------------------------------------------------- files, cache, bytes


def test_a_failed_compile_leaves_every_output_untouched(tmp_path, capsys):
    source = tmp_path / "m.mx"
    source.write_text(SIMPLE, encoding="utf-8")
    output = tmp_path / "out.py"
    output.write_text("old\n", encoding="utf-8")
    (tmp_path / "adir").mkdir()
    assert main(["compile", str(source), "-o", str(output), "--test", str(tmp_path / "adir")]) == 1
    assert "is a directory" in capsys.readouterr().err
    assert output.read_text(encoding="utf-8") == "old\n"


@pytest.mark.parametrize(
    "where, fragment",
    [
        ("adir", "is a directory"),
        ("afile/out.py", "is a file, not a directory"),
        ("readonly/out.py", "permission denied"),
    ],
)
def test_output_errors_are_messages_not_tracebacks(where, fragment, tmp_path, capsys):
    source = tmp_path / "m.mx"
    source.write_text(SIMPLE, encoding="utf-8")
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("", encoding="utf-8")
    (tmp_path / "readonly").mkdir()
    (tmp_path / "readonly").chmod(0o500)
    if where.startswith("readonly") and os.access(tmp_path / "readonly", os.W_OK):
        pytest.skip("running as root: a read-only directory is writable")
    assert main(["compile", str(source), "-o", str(tmp_path / where)]) == 1
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err


def test_generated_files_get_the_usual_mode(tmp_path):
    source = tmp_path / "m.mx"
    source.write_text(SIMPLE, encoding="utf-8")
    assert (
        main(
            ["compile", str(source), "-o", str(tmp_path / "o.py"), "--test", str(tmp_path / "t.py")]
        )
        == 0
    )
    umask = os.umask(0)
    os.umask(umask)
    for name in ("o.py", "t.py"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o666 & ~umask


def test_a_proof_does_not_depend_on_how_busy_the_machine_is():
    """The issue's reproducer: proved with two cores kept busy, as on an idle machine."""
    source = SIMPLE + "scaling C(r) = r^7 - 2*r^5 + 3*r^3 + r;\n"
    idle = compile_text(source).obligations["C"]
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        busy = compile_text(source).obligations["C"]
    finally:
        for burner in burners:
            burner.kill()
    assert idle.status == busy.status == "proved" and idle.detail == busy.detail


@pytest.mark.parametrize("damage", ["empty", "truncated", "tampered"])
def test_a_damaged_cache_entry_is_compiled_anew(damage, tmp_path, monkeypatch):
    monkeypatch.setenv("DLREWARD_CACHE", str(tmp_path / "cache"))
    text = SIMPLE.replace("x > 0", "x > 0.25")
    module = dlreward.compile_source(text, f"cached_{damage}.mx")
    path = Path(module.__file__)
    original = path.read_text(encoding="utf-8")
    damaged = {
        "empty": "",
        "truncated": original[: original.index("_min, _max")],
        "tampered": original.replace("_t0 = x - 0.25", "_t0 = x - 100.0"),
    }[damage]
    assert damaged != original
    path.write_text(damaged, encoding="utf-8")
    sys.modules.pop(path.stem, None)
    again = dlreward.compile_source(text, f"cached_{damage}.mx")
    assert path.read_text(encoding="utf-8") == original
    assert again.m_robustness(1.0) == 0.75


def test_an_unwritable_cache_falls_back_to_a_private_one(tmp_path, monkeypatch):
    blocked = tmp_path / "cache"
    blocked.write_text("a file where the cache directory should be", encoding="utf-8")
    monkeypatch.setenv("DLREWARD_CACHE", str(blocked))
    with pytest.warns(RuntimeWarning, match="cannot write the cache directory"):
        module = dlreward.compile_source(SIMPLE, "fallback.mx")
    assert module.m_verdict(1.0) is True
    assert not str(module.__file__).startswith(str(blocked))


def test_error_lines_are_counted_like_the_parser_counts_them():
    source = "state x;\f param A = 1;\v\nmonitor m = y > 0;\n"
    message = user_error(source)
    head, quoted = message.split("\n")[:2]
    assert head.startswith("f.mx:2:13: error: undefined symbol 'y'")
    assert quoted.strip() == "monitor m = y > 0;"


def test_keywords_are_whole_words():
    module = dlreward.compile_source(
        "state trueSpeed, falsely, paramount, ifx;\n"
        "monitor m = trueSpeed > falsely & paramount >= ifx;\n",
        "words.mx",
    )
    assert module.m_verdict(2.0, 1.0, 1.0, 1.0) and not module.m_verdict(1.0, 2.0, 1.0, 1.0)
