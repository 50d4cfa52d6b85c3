"""The fault cases, on real processes: kills at every step and at random moments (the output
absent or complete, nothing left after the next run), Ctrl-C and SIGTERM (one line, nothing
left), two concurrent runs (one refused at once), a full filesystem and a file size limit
(refused before computing; failing writes one line, nothing left).

Each run is ``python -m pincal.cli`` with its own ``$TMPDIR``, so that its work folders can be
counted. A "kill at step k" run has the file system calls pincal moves outputs with (``mkdir``,
``rename``, ``replace``, ``unlink``, ``rmdir``, the no-replace rename) wrapped so that the k-th
one kills the process first: every instant between two steps is tried.
"""

from __future__ import annotations

import random
import shutil
import signal
import subprocess

import pytest

from helpers.filesystems import (
    file_size_limit,
    leftovers,
    pincal_command,
    pincal_env,
    small_filesystem,
    wait_for,
    work_folders,
)
from pincal.cli import main
from pincal.util.locks import remove_stale_work_folders
from pincal.util.marker import check_result
from pincal.util.output import FILE, FOLDER, Output, claim_outputs

KILL_AT_STEP = """
import os, signal
import pincal.util.output as output, pincal.util.renames as renames
calls = [0]
def killing(f):
    def step(*args, **kwargs):
        calls[0] += 1
        if calls[0] == {step}:
            os.kill(os.getpid(), signal.SIGKILL)
        return f(*args, **kwargs)
    return step
for name in ("mkdir", "rename", "replace", "unlink", "rmdir"):
    setattr(os, name, killing(getattr(os, name)))
renames.rename_noreplace = output.rename_noreplace = killing(renames.rename_noreplace)
"""

NO_SPACE_CHECK = "import pincal.util.output as output\noutput.reserve_space = lambda *args, **kwargs: None"


def _run(args, tmpdir, code=None, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(pincal_command(*args, code=code), env=pincal_env(tmpdir), capture_output=True, text=True,
                          timeout=300, **kwargs)


@pytest.fixture(scope="module")
def results(kr5_files, tmp_path_factory):
    """The measurement file, and the dh.csv of its circle point result (old) and refined result (new)."""
    meas, _ = kr5_files
    folder = tmp_path_factory.mktemp("reference")
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(folder / "old"), "--no-refine"]) == 0
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(folder / "new")]) == 0
    return meas, (folder / "old" / "dh.csv").read_text(), (folder / "new" / "dh.csv").read_text()


def _state(out) -> str:
    """``absent``, or the dh.csv of a complete result (its marker lists exactly what it holds)."""
    if not out.exists():
        return "absent"
    check = check_result(out)
    assert check.replaceable, check.reason
    return (out / "dh.csv").read_text()


def _next_run_leaves_nothing(folder, names, tmpdir, kinds) -> None:
    """What the next run does first (claims, stale work folders), then nothing but the outputs is left."""
    with claim_outputs([Output(folder / n, k) for n, k in zip(names, kinds)], force=True):
        pass
    remove_stale_work_folders(tmpdir)
    for name in names:
        assert leftovers(folder, name) == []
    assert work_folders(tmpdir) == []


@pytest.mark.slow
@pytest.mark.parametrize("previous", [True, False], ids=["replacing", "new"])
def test_a_kill_at_every_step_of_identify_leaves_the_old_or_the_new_result(results, tmp_path, previous):
    meas, old, new = results
    out, tmpdir = tmp_path / "out", tmp_path / "tmp"
    tmpdir.mkdir()
    args = ["identify", str(meas), "--robot", "kr5", "--out", str(out), "--force"]
    seen = set()
    for step in range(1, 200):
        shutil.rmtree(out, ignore_errors=True)
        if previous:
            assert main([*args[:-1], "--no-refine"]) == 0
        done = _run(args, tmpdir, KILL_AT_STEP.format(step=step))
        state = _state(out)  # absent too when replacing: killed between the two renames
        seen.add(state)
        assert state in ("absent", old, new), f"step {step}"
        _next_run_leaves_nothing(tmp_path, ["out"], tmpdir, [FOLDER])
        after = _state(out)  # the next run resolved the leftovers: the old result back in its place
        assert after == (old if previous and state == "absent" else state), f"step {step}"
        assert previous or state != old
        if done.returncode == 0:
            break
        assert done.returncode == -signal.SIGKILL, done.stderr
    assert done.returncode == 0 and step > 10
    assert seen == ({"absent", old, new} if previous else {"absent", new})


@pytest.mark.slow
def test_a_kill_at_every_step_of_simulate_leaves_each_output_old_or_new(tmp_path):
    tmpdir, meas, truth = tmp_path / "tmp", tmp_path / "m.csv", tmp_path / "truth"
    tmpdir.mkdir()
    base = ["simulate", "--robot", "kr5", "--points", "8", "--out", str(meas), "--truth", str(truth), "--force"]

    def state() -> tuple[str, str]:
        truth_state = "absent" if not truth.exists() else (truth / "perturbation.json").read_text()
        assert truth_state == "absent" or check_result(truth).replaceable
        return meas.read_text(), truth_state

    assert main([*base, "--seed", "1"]) == 0
    old = state()
    for step in range(1, 200):
        done = _run([*base, "--seed", "2"], tmpdir, KILL_AT_STEP.format(step=step))
        now = state()
        if done.returncode == 0:
            break
        assert done.returncode == -signal.SIGKILL, done.stderr
        # The truth moves in first, then the file: never a new file beside an old truth.
        assert now[0] == old[0] or now[1] not in (old[1], "absent"), f"step {step}"
        _next_run_leaves_nothing(tmp_path, ["m.csv", "truth"], tmpdir, [FILE, FOLDER])
        assert state() == (now if now[1] != "absent" else (now[0], old[1])), f"step {step}"
        assert main([*base, "--seed", "1"]) == 0  # the old outputs back for the next step
    assert now[0] != old[0] and now[1] != old[1] and step > 5


@pytest.mark.slow
def test_kills_at_random_moments_leave_the_output_absent_or_complete(results, tmp_path):
    meas, old, new = results
    out, tmpdir = tmp_path / "out", tmp_path / "tmp"
    tmpdir.mkdir()
    args = ["identify", str(meas), "--robot", "kr5", "--out", str(out), "--force"]
    rng = random.Random(7)
    for trial in range(8):
        proc = subprocess.Popen(pincal_command(*args), env=pincal_env(tmpdir), stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True)
        wait_for(tmp_path / ".out.pincal-lock")  # claimed: from here on it writes
        try:
            proc.wait(timeout=rng.uniform(0.0, 2.0))
        except subprocess.TimeoutExpired:
            proc.kill()
        proc.communicate()
        assert _state(out) in ("absent", old, new), f"trial {trial}"
        again = _run(args, tmpdir)  # the next run: resolves what the killed one left, then writes
        assert again.returncode == 0, again.stderr
        assert _state(out) == new and leftovers(tmp_path, "out") == [] and work_folders(tmpdir) == []


@pytest.mark.slow
@pytest.mark.parametrize("signum, status, words", [(signal.SIGINT, 130, "interrupted (Ctrl-C)"),
                                                   (signal.SIGTERM, 143, "stopped by SIGTERM")])
def test_ctrl_c_and_sigterm_unwind_in_one_line_leaving_nothing(results, tmp_path, signum, status, words):
    meas, old, _ = results
    out, tmpdir = tmp_path / "out", tmp_path / "tmp"
    tmpdir.mkdir()
    assert main(["identify", str(meas), "--robot", "kr5", "--out", str(out), "--no-refine"]) == 0
    proc = subprocess.Popen(pincal_command("identify", str(meas), "--robot", "kr5", "--out", str(out), "--force"),
                            env=pincal_env(tmpdir), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for(tmp_path / ".out.pincal-lock")
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == status
    assert stderr.strip().splitlines() == [f"pincal identify: {words}; nothing written"]
    assert _state(out) == old and leftovers(tmp_path, "out") == [] and work_folders(tmpdir) == []


@pytest.mark.slow
def test_two_runs_into_one_output_one_writes_the_other_is_refused(results, tmp_path):
    meas, _, new = results
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    for trial in range(4):
        out = tmp_path / f"out{trial}"
        command = pincal_command("identify", str(meas), "--robot", "kr5", "--out", str(out))
        procs = [subprocess.Popen(command, env=pincal_env(tmpdir), stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, text=True) for _ in range(2)]
        ends = sorted((p.wait(timeout=300), p.stderr.read()) for p in procs)
        for p in procs:
            p.stderr.close()
        (ok, _), (refused, err) = ends
        assert (ok, refused) == (0, 2), ends
        line, = err.strip().splitlines()
        # The other run named by its pid, or not yet (its claim written but not its pid), or done.
        assert "another pincal run " in line or "exists (a pincal result)" in line, line
        assert _state(out) == new and leftovers(tmp_path, out.name) == []


def test_a_full_filesystem_is_refused_before_computing_and_when_writing(results, tmp_path, capsys, monkeypatch):
    """A 16 KiB tmpfs (root; elsewhere the file size limit test below stands for it)."""
    meas, _, _ = results
    with small_filesystem(tmp_path / "small", 16 * 1024) as mounted:
        if not mounted:
            test_a_file_size_limit_is_refused_before_computing_and_when_writing(results, tmp_path)
            return
        out = tmp_path / "small" / "result"

        def never(*args, **kwargs):
            raise AssertionError("computed before the space was checked")

        with monkeypatch.context() as patch:
            patch.setattr("pincal.pipeline.calibrate", never)
            assert main(["identify", str(meas), "--robot", "kr5", "--out", str(out)]) == 2
        line, = capsys.readouterr().err.strip().splitlines()
        assert line.startswith(f"pincal identify: error: {out}: pincal will write about ") and "free" in line, line
        monkeypatch.setattr("pincal.util.output.reserve_space", lambda *args, **kwargs: None)
        assert main(["identify", str(meas), "--robot", "kr5", "--out", str(out)]) == 2
        line, = capsys.readouterr().err.strip().splitlines()
        assert line.startswith(f"pincal identify: error: {out}/") and line.endswith("No space left on device"), line
        assert list((tmp_path / "small").iterdir()) == []


def test_a_file_size_limit_is_refused_before_computing_and_when_writing(results, tmp_path):
    meas, _, _ = results
    out, tmpdir = tmp_path / "result", tmp_path / "tmp"
    tmpdir.mkdir(exist_ok=True)
    args = ["identify", str(meas), "--robot", "kr5", "--out", str(out), "--no-refine"]
    done = _run(args, tmpdir, preexec_fn=file_size_limit(4096))
    assert done.returncode == 2 and done.stdout == ""  # before any computation: nothing printed
    line, = done.stderr.strip().splitlines()
    assert "the file size limit (ulimit -f) is 4 KiB" in line, line
    done = _run(args, tmpdir, NO_SPACE_CHECK, preexec_fn=file_size_limit(4096))
    assert done.returncode == 2, done.stderr
    line, = done.stderr.strip().splitlines()
    assert line.startswith(f"pincal identify: error: {out}/") and line.endswith("File too large"), line
    assert not out.exists() and leftovers(tmp_path, "result") == [] and work_folders(tmpdir) == []
