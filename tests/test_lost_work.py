"""No command eats its own input (issue 19, "Lost work"): each refusal happens before anything
is written, names the path, and leaves the input's bytes as they were."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from dlreward.cli import main

ROOT = Path(__file__).resolve().parents[1]
MONITOR = "state x;\nmonitor m = x > 0 & x+ < 1;\n"


@pytest.fixture()
def folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "v.mx").write_text(MONITOR)
    return tmp_path


def refused(argv, capsys, *inputs) -> str:
    before = {path: Path(path).read_bytes() for path in inputs}
    assert main(argv) == 1
    for path, data in before.items():
        assert Path(path).read_bytes() == data, f"{path} was changed"
    return capsys.readouterr().err


@pytest.mark.parametrize("output", ["v.mx", "./v.mx", "sub/../v.mx"])
def test_compile_refuses_an_output_that_is_its_source(folder, capsys, output):
    (folder / "sub").mkdir()
    err = refused(["compile", "v.mx", "-o", output], capsys, "v.mx")
    assert f"output {Path(output)} is the input file v.mx: refusing to overwrite it" in err


def test_compile_refuses_a_symbolic_link_to_its_source(folder, capsys):
    os.symlink("v.mx", folder / "link.py")
    err = refused(["compile", "v.mx", "-o", "link.py"], capsys, "v.mx")
    assert "output link.py is the input file v.mx" in err


def test_compile_refuses_a_sign_test_over_its_source(folder, capsys):
    err = refused(["compile", "v.mx", "-o", "out.py", "--test", "v.mx"], capsys, "v.mx")
    assert "--test v.mx is the input file v.mx" in err
    assert not (folder / "out.py").exists()  # nothing written, not even the module


def test_compile_refuses_a_support_file_over_its_source(folder, capsys):
    # the sign test's support file goes beside it, here a link to the source
    os.symlink("v.mx", folder / "_signtest_support.py")
    err = refused(["compile", "v.mx", "-o", "out.py", "--test", "test_v.py"], capsys, "v.mx")
    assert "_signtest_support.py is not a sign test support file that dlreward wrote" in err
    assert not (folder / "out.py").exists() and not (folder / "test_v.py").exists()


def test_compile_refuses_an_output_over_an_imported_file(folder, capsys):
    (folder / "rules.mx").write_text(MONITOR)
    (folder / "main.mx").write_text('import "rules.mx";\n')
    err = refused(["compile", "main.mx", "-o", "rules.mx"], capsys, "rules.mx", "main.mx")
    assert "output rules.mx is the input file" in err and "rules.mx" in err


def test_monitor_refuses_to_replace_the_keymaera_x_model(folder, capsys):
    model = folder / "slc.kyx"
    model.write_bytes((ROOT / "models" / "slc.kyx").read_bytes())
    err = refused(["monitor", "slc.kyx", "-o", "./slc.kyx"], capsys, "slc.kyx")
    assert "output ./slc.kyx is the input file slc.kyx" in err


def test_resuming_a_run_that_does_not_exist_is_an_error(folder, capsys):
    pytest.importorskip("jax")
    assert main(["train", "--out", "runs/nonexist", "--resume", "--library", "jax"]) == 1
    assert "--resume: runs/nonexist holds no run to resume" in capsys.readouterr().err
    assert not (folder / "runs").exists()
