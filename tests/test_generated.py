"""generated/ is what the compiler makes of models/ today (the CI regression check)."""

from pathlib import Path

from dlreward.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_generated_matches_models(capsys):
    status = main(
        ["check", "--models", str(ROOT / "models"), "--generated", str(ROOT / "generated")]
    )
    assert status == 0, capsys.readouterr().err
    assert "up to date" in capsys.readouterr().out


def test_every_model_has_module_and_sign_test():
    for model in sorted((ROOT / "models").glob("*.mx")):
        assert (ROOT / "generated" / f"{model.stem}_reward.py").is_file()
        assert (ROOT / "generated" / f"test_{model.stem}_reward.py").is_file()
    assert (ROOT / "generated" / "_signtest_support.py").is_file()  # the checks they import
