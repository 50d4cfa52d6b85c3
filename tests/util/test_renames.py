"""What a stopped run left beside an output, as the next claim resolves it: removed, put back, or
named; never guessed."""

from __future__ import annotations

import json

import pytest

from pincal.errors import OutputRefusedError
from pincal.util.marker import MARKER, write_marker
from pincal.util.output import FOLDER, Output, claim_outputs
from pincal.util.renames import output_path, recover

DEAD = 4999999  # above Linux's pid limit (2^22): no live process has it


def _result(folder, text: str, pid: int | None = None):
    folder.mkdir()
    (folder / "dh.csv").write_text(text)
    write_marker(folder, "pincal test")
    if pid is not None:  # as the run ``pid`` wrote it
        data = json.loads((folder / MARKER).read_text())
        (folder / MARKER).write_text(json.dumps({**data, "pid": pid}))
    return folder


def _claim(path):
    with claim_outputs([Output(path, FOLDER, "--out")], force=True):
        pass


def _names(folder):
    return sorted(p.name for p in folder.iterdir())


def test_staging_of_a_stopped_run_is_removed(tmp_path):
    out = _result(tmp_path / "out", "previous")
    (tmp_path / f".out.pincal-{DEAD}.new").mkdir()
    (tmp_path / f".out.pincal-{DEAD}.new" / "dh.csv").write_text("half")
    (tmp_path / f".out.pincal-{DEAD}.tmp").write_text("half")
    (tmp_path / f".other.pincal-{DEAD}.new").mkdir()  # another output's: not this claim's business
    _claim(out)
    assert _names(tmp_path) == [f".other.pincal-{DEAD}.new", "out"]
    assert (out / "dh.csv").read_text() == "previous"


def test_a_result_moved_aside_by_a_run_stopped_before_its_second_rename_is_put_back(tmp_path):
    _result(tmp_path / f".out.pincal-{DEAD}.old", "previous")
    _result(tmp_path / f".out.pincal-{DEAD}.new", "new, complete")
    _claim(tmp_path / "out")
    assert _names(tmp_path) == ["out"] and (tmp_path / "out" / "dh.csv").read_text() == "previous"


def test_a_replaced_result_is_removed_once_its_replacement_is_in_place(tmp_path):
    _result(tmp_path / f".out.pincal-{DEAD}.old", "previous")
    _result(tmp_path / "out", "new", pid=DEAD)
    _claim(tmp_path / "out")
    assert _names(tmp_path) == ["out"] and (tmp_path / "out" / "dh.csv").read_text() == "new"


def test_a_result_whose_removal_had_begun_is_removed(tmp_path):
    old = _result(tmp_path / f".out.pincal-{DEAD}.old", "previous")
    (old / MARKER).unlink()  # removal begins with the marker
    _result(tmp_path / "out", "new", pid=DEAD)
    _claim(tmp_path / "out")
    assert _names(tmp_path) == ["out"]


def test_an_old_result_beside_an_output_that_run_did_not_write_is_named(tmp_path):
    _result(tmp_path / f".out.pincal-{DEAD}.old", "previous")
    _result(tmp_path / "out", "someone else's", pid=DEAD + 1)
    with pytest.raises(OutputRefusedError) as err:
        _claim(tmp_path / "out")
    assert f".out.pincal-{DEAD}.old" in str(err.value) and "keep the one you want" in str(err.value)
    assert _names(tmp_path) == [f".out.pincal-{DEAD}.old", "out"]  # both kept
    assert (tmp_path / "out" / "dh.csv").read_text() == "someone else's"


def test_staging_this_process_uses_is_left_alone(tmp_path):
    active = tmp_path / f".out.pincal-{DEAD}.new"
    active.mkdir()
    recover(tmp_path / "out", tmp_path / "out", {active})
    assert active.is_dir()


def test_messages_show_the_output_not_its_staging_name(tmp_path):
    assert output_path(tmp_path / ".out.pincal-12.new" / "dh.csv") == str(tmp_path / "out" / "dh.csv")
    assert output_path("a/.m.csv.pincal-3.tmp") == "a/m.csv"
    assert output_path("a/.hidden.csv") == "a/.hidden.csv"
