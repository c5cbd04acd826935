"""`dlreward plot` on the command line (issue 31): the picture's files, their formats, and a
command line that loads matplotlib only when it draws. What the picture shows is
tests/test_plot.py's."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest

from dlreward.cli import main

pytest.importorskip("matplotlib")

ROOT = Path(__file__).resolve().parents[1]
SLC = ROOT / "models" / "slc.mx"


def test_the_command_writes_png_and_svg(tmp_path, capsys):
    png, svg = tmp_path / "slc.png", tmp_path / "slc.svg"
    status = main(
        [
            "plot",
            str(SLC),
            "--x",
            "v",
            "--y",
            "e-p",
            "--at",
            "p=0",
            "vdes=13.89",
            "d=0",
            "a+=1",
            "--x-range",
            "-2",
            "20",
            "--y-range",
            "-10",
            "80",
            "--points",
            "41",
            "31",
            "--reward",
            "PBRS",
            "-o",
            str(png),
            "-o",
            str(svg),
        ]
    )
    assert status == 0
    assert capsys.readouterr().out.strip() == f"wrote {png}, {svg}"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert ElementTree.parse(svg).getroot().tag == "{http://www.w3.org/2000/svg}svg"
    first = svg.read_bytes()
    main(
        [
            "plot",
            str(SLC),
            "--x",
            "v",
            "--y",
            "e-p",
            "--at",
            "p=0",
            "vdes=13.89",
            "d=0",
            "a+=1",
            "--x-range",
            "-2",
            "20",
            "--y-range",
            "-10",
            "80",
            "--points",
            "41",
            "31",
            "--reward",
            "PBRS",
            "-o",
            str(svg),
        ]
    )
    assert svg.read_bytes() == first  # no date, no random element ids


def test_the_command_refuses_an_unknown_format_before_compiling(tmp_path, capsys):
    status = main(
        [
            "plot",
            str(tmp_path / "absent.mx"),
            "--x",
            "v",
            "--y",
            "e-p",
            "-o",
            str(tmp_path / "slc.jpg"),
        ]
    )
    assert status == 1
    assert "the suffix names the format" in capsys.readouterr().err


def test_the_command_line_loads_no_matplotlib_until_it_draws():
    code = (
        "import sys\nfrom dlreward.cli import main\n"
        "for argv in (['--help'], ['plot', '--help']):\n"
        "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
        "print('matplotlib' in sys.modules)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True
    )
    assert result.stdout.strip().splitlines()[-1] == "False"
