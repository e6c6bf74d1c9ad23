"""Tests of the command-line entry points shared by every command."""

import json
import subprocess
import sys

from biped.cli import main


def test_info_json(capsys):
    assert main(["info", "--json", "--passive", "stance_ankle"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["passive"] == "stance_ankle"
    assert out["params"]["m_T"] == 20.0 and out["leg_length"] == 0.8


def test_bad_input_gives_exit_code_2_and_message(capsys):
    assert main(["info", "--passive", "elbow"]) == 2
    assert "elbow" in capsys.readouterr().err


def test_module_entry_point_runs():
    out = subprocess.run([sys.executable, "-m", "biped", "--help"], capture_output=True, text=True, check=True)
    assert "info" in out.stdout
