"""The ``pincal`` command line as a whole: the help of every command, errors in one line, and the console
script's exit status and output."""

from __future__ import annotations

import pytest

from pincal.cli import main


def test_unknown_robot_is_one_line(tmp_path, capsys):
    assert main(["plan", "--robot", "no_such_robot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown robot" in err[0]


@pytest.mark.parametrize("command", ["simulate", "identify", "demo", "plan", "view"])
def test_help_is_complete(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "usage: pincal " + command in text
    for action_line in text.splitlines():
        if action_line.strip().startswith("--") and "  " in action_line.strip():
            assert len(action_line.strip().split("  ", 1)[1].strip()) > 3


def test_top_level_help_lists_commands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for command in ("simulate", "identify", "demo", "plan", "view"):
        assert command in text


def test_the_console_script_exits_with_the_status_and_every_line_written(kr5_files, tmp_path):
    """``run`` skips the interpreter's teardown: the piped output must still all be there,
    and the exit status be main's (0, or 2 with one line on stderr)."""
    import subprocess
    import sys

    meas, _ = kr5_files
    command = [sys.executable, "-m", "pincal.cli", "identify", str(meas), "--robot", "kr5"]
    done = subprocess.run([*command, "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.rstrip().splitlines()[-1].startswith(f"wrote {tmp_path / 'out'}")
    assert (tmp_path / "out" / "report.json").is_file()
    again = subprocess.run([*command, "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert again.returncode == 2 and again.stdout == ""
    assert len(again.stderr.strip().splitlines()) == 1 and "error" in again.stderr
