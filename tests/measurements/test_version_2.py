"""Version 2 of the measurement file: units, targets, sweeps, couplings, base device; the writer's
round trips; the guards (lock and limit tolerance). The oracle is the corpus generator's own
model angles and the version 1 twin of each file (``tests/data/make_bad_corpus.py``)."""

from __future__ import annotations

import importlib.util
from dataclasses import replace
from types import SimpleNamespace
from unittest import mock

import numpy as np
import pytest

from helpers import BACKENDS, DATA, numbers_by
from pincal.errors import MeasurementFileError, MeasurementUnitsError
from pincal.measurements import (
    BASE,
    LOCK_TOLERANCE,
    POSE,
    Coupling,
    Measurements,
    _fast2,
    _slow,
    check_degenerate,
    parse_coupling,
    read_measurements,
    write_measurements,
)

GOOD = DATA / "good"
NAMES = tuple(f"joint_a{i}" for i in range(1, 7))
LOWER = np.radians([-155.0, -180.0, -15.0, -350.0, -130.0, -350.0])
UPPER = np.radians([155.0, 65.0, 158.0, 350.0, 130.0, 350.0])
KR5 = SimpleNamespace(joint_names=NAMES, lower=LOWER, upper=UPPER, reach=None)

_spec = importlib.util.spec_from_file_location("make_bad_corpus", DATA / "make_bad_corpus.py")
corpus = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(corpus)


def read(path, **kwargs) -> Measurements:
    return read_measurements(path, KR5, **kwargs)


def assert_close(a, b, rtol=1e-12):
    np.testing.assert_allclose(a, b, rtol=rtol, atol=0, equal_nan=True)


def assert_same(a: Measurements, b: Measurements, rtol: float = 0.0) -> None:
    np.testing.assert_array_equal(a.kind, b.kind)
    (np.testing.assert_array_equal if rtol == 0 else lambda x, y: assert_close(x, y, rtol))(a.q, b.q)
    (np.testing.assert_array_equal if rtol == 0 else lambda x, y: assert_close(x, y, rtol))(a.points, b.points)
    np.testing.assert_array_equal(a.target, b.target)
    np.testing.assert_array_equal(a.sweep, b.sweep)
    assert (a.targets, a.couplings, a.base_frame) == (b.targets, b.couplings, b.base_frame)


# ----------------------------------------------------------------------------- reading


def test_mm_deg_file_equals_its_si_twin():
    v1, v2 = read(GOOD / "kr5_sweeps.csv"), read(GOOD / "kr5_v2_mm_deg.csv")
    assert v2.version == 2 and v2.units == ("mm", "deg") and v2.targets == ("smr1",)
    assert_close(v2.q, v1.q)
    assert_close(v2.points, v1.points)
    np.testing.assert_array_equal(v2.kind, v1.kind)
    np.testing.assert_array_equal(v2.sweep, v1.sweep)
    np.testing.assert_array_equal(v2.target, v1.target)  # one target: 0, -1 on base rows
    np.testing.assert_array_equal(v2.source_lines, v1.source_lines)


def test_v2_without_v2_features_reads_as_v1(tmp_path):
    """The version 1 file with only its version line changed: the v2 parser, same value."""
    v1 = read(GOOD / "kr5_sweeps.csv")
    path = tmp_path / "v2.csv"
    path.write_bytes((GOOD / "kr5_sweeps.csv").read_bytes().replace(b"v1", b"v2", 1))
    with mock.patch.object(_slow, "_parse_slow", side_effect=AssertionError("slow path ran")):
        v2 = read(path)
    assert v2.version == 2 and v2.targets == ()
    assert_same(v2, v1)
    assert_same(read(GOOD / "kr5_v2_si.csv"), replace(v1, targets=("smr1",)))


# The corpus comes from a KR5-like arm, not the kr5 URDF: model_check rightly warns.
@pytest.mark.filterwarnings("ignore::pincal.PincalWarning")
def test_v1_like_v2_file_calibrates_as_before():
    from pincal.pipeline import calibrate
    from pincal.robot.load import load_robot

    robot = load_robot("kr5")
    a = calibrate(read_measurements(GOOD / "kr5_sweeps.csv", robot), robot, joint_refinement=False)
    b = calibrate(read_measurements(GOOD / "kr5_v2_si.csv", robot), robot, joint_refinement=False)
    for name in ("b", "theta", "a", "alpha"):
        np.testing.assert_array_equal(getattr(b.identified.params, name), getattr(a.identified.params, name))


def test_rich_file_against_the_generator():
    meas = read(GOOD / "kr5_v2_rich.csv")
    assert meas.targets == ("smr1", "smr2") and meas.n_targets == 2
    assert meas.base_frame == "device" and len(meas.base_rows()) == 0
    assert meas.couplings == (Coupling(2, 1.0, 1),)
    sweeps = corpus.rich_sweeps()
    # Sweeps by joint, then first row: a1 (points only), a2 twice, a3, a4, a5; a6 has none.
    assert meas.n_sweeps == 6
    assert [meas.sweep_joint(s) for s in range(6)] == [0, 1, 1, 2, 3, 4]
    assert [meas.points_only(s) for s in range(6)] == [True] + [False] * 5
    for s, (_, j, q, points_only) in enumerate(sweeps[:-1]):
        rows = meas.rows_of_sweep(s)
        assert rows.size == 2 * len(q) - 1  # smr2 hidden once
        expected = np.repeat(q, 2, axis=0)[np.arange(2 * len(q)) != 7]
        if points_only:
            assert np.isnan(meas.q[rows, j]).all()
            expected[:, j] = np.nan
        assert_close(meas.q[rows], expected, rtol=1e-9)  # model angles, the coupling undone
    poses = meas.pose_rows()
    assert_close(meas.q[poses], np.repeat(sweeps[-1][2], 2, axis=0), rtol=1e-9)
    assert (meas.sweep[poses] == -1).all() and (meas.target[poses] == [0, 1] * 4).all()
    # The points: the generator's forward kinematics of the model angles, 20 µm noise.
    row = meas.rows_of_sweep(1)[0]
    fixture = corpus.TARGETS[meas.targets[meas.target[row]]]
    np.testing.assert_allclose(meas.points[row], corpus._fk_point(meas.q[row], fixture), atol=1e-4)
    for name in ("target", "sweep", "q"):
        assert not getattr(meas, name).flags.writeable


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", ["kr5_v2_rich.csv", "kr5_v2_mm_deg.csv", "kr5_v2_si.csv"])
def test_v2_fast_path_equals_slow_path(name, backend):
    with numbers_by(backend), mock.patch.object(_slow, "_parse_slow", side_effect=AssertionError("slow path ran")):
        fast = read(GOOD / name)
    with mock.patch("pincal.measurements.read.parse_fast_v2", side_effect=_fast2.Fallback), \
            mock.patch.object(_slow, "parse_fast_v2", side_effect=_fast2.Fallback):
        slow = read(GOOD / name)
    assert_same(fast, slow)
    np.testing.assert_array_equal(fast.source_lines, slow.source_lines)


def test_v2_fast_path_gives_up_on_a_literal_nan(tmp_path):
    path = tmp_path / "nan.csv"
    text = (GOOD / "kr5_v2_rich.csv").read_text().replace(",,-1.210000", ",nan,-1.210000", 1)
    path.write_text(text)
    with pytest.raises(MeasurementFileError, match="non-finite value 'nan' in column 'joint_a1'") as info:
        read(path)
    assert info.value.line == 6


def test_jitter_within_the_default_lock_tolerance():
    assert LOCK_TOLERANCE == 2e-4
    meas = read(GOOD / "kr5_sweeps_jitter.csv")
    assert meas.n_sweeps == 6
    with pytest.raises(MeasurementFileError, match="raise --lock-tolerance"):
        read(GOOD / "kr5_sweeps_jitter.csv", lock_tolerance=1e-6)


def test_jitter_in_v2_keeps_one_sweep_and_names_the_tolerance(tmp_path):
    path = tmp_path / "jitter_v2.csv"
    path.write_bytes((GOOD / "kr5_sweeps_jitter.csv").read_bytes().replace(b"v1", b"v2", 1))
    assert read(path).n_sweeps == 6
    with pytest.raises(MeasurementFileError, match="raise --lock-tolerance") as info:
        read(path, lock_tolerance=1e-6)
    assert "has 1 point" in info.value.reason


def test_limit_tolerance_is_a_parameter():
    path = DATA / "bad" / "limit_slightly_beyond.csv"
    assert len(read(path, limit_tolerance=3e-3)) == 57
    with pytest.raises(MeasurementUnitsError) as info:
        read(path)
    assert "degrees" not in info.value.reason


def test_degrees_only_when_they_fit_degrees(tmp_path):
    """joint_a4 (limits ±350°) swept over [-54, 306]: as degrees within the limits, so degrees;
    a hundred times that: degrees would not fit either, so only the excess is named (more than a
    turn: no --limit-tolerance stands for that)."""
    meas = read(GOOD / "kr5_sweeps.csv")
    q = meas.q.copy()
    q[meas.sweep_rows(3), 3] *= 300.0
    path = tmp_path / "m.csv"
    write_measurements(replace(meas, q=q), path)
    with pytest.raises(MeasurementUnitsError, match="look like degrees"):
        read(path)
    q[meas.sweep_rows(3), 3] *= 100.0
    write_measurements(replace(meas, q=q), path)
    with pytest.raises(MeasurementUnitsError, match="beyond the limit by .* more than a turn") as info:
        read(path)
    assert "degrees" not in info.value.reason and "--limit-tolerance" not in info.value.reason
    wild = int(np.count_nonzero(np.abs(q[:, 3]) > UPPER[3] + 2 * np.pi))  # the limits are ±350°
    assert wild > 1 and info.value.line == 35
    assert f"nor are {wild - 1} more of its values; check their unit" in info.value.reason


def test_api_couplings_undo_a_controller_coupling():
    path = DATA / "bad" / "locked_joint_follows_swept.csv"
    coupling = parse_coupling("joint_a3 += 1 * joint_a2", NAMES)
    assert coupling == Coupling(2, 1.0, 1)
    meas = read(path, couplings=[coupling])
    rows = meas.sweep_rows(1)
    # model angle of joint_a3 = reading_a3 + reading_a2: locked again (at LOCK_a3 + LOCK_a2)
    np.testing.assert_allclose(meas.q[rows, 2], corpus.LOCKS[2] + corpus.LOCKS[1], atol=2e-6)
    rows_text = [line.split(",") for line in path.read_text().splitlines()[4:]]
    raw = np.array([[float(c) if c else np.nan for c in cells[1:7]] for cells in rows_text])
    assert_close(meas.readings(meas.q), raw, rtol=1e-12)


def test_a_joint_coupled_by_the_file_and_the_api_is_refused():
    with pytest.raises(MeasurementFileError, match="coupled both") as info:
        read(GOOD / "kr5_v2_rich.csv", couplings=[Coupling(2, 0.5, 0)])
    assert info.value.line == 3


@pytest.mark.parametrize("text, word", [
    ("joint_a3 = joint_a2", "malformed"), ("joint_a3 += 1 * joint_a9", "not in the chain"),
    ("joint_a3 += 2 * joint_a3", "itself"), ("joint_a3 += x * joint_a2", "malformed"),
])
def test_parse_coupling_refuses(text, word):
    with pytest.raises(ValueError, match=word):
        parse_coupling(text, NAMES)


def test_parse_coupling_reads_signs_and_exponents():
    assert parse_coupling("  joint_a2+=-0.5e-1*joint_a1 ", NAMES) == Coupling(1, -0.05, 0)


def test_readings_and_reading_offsets_invert_the_couplings():
    rng = np.random.default_rng(0)
    meas = replace(read(GOOD / "kr5_sweeps.csv"), couplings=(Coupling(2, 1.0, 1), Coupling(5, -0.3, 4)))
    r = rng.uniform(-1, 1, (10, 6))
    model = r.copy()
    model[:, 2] += r[:, 1]
    model[:, 5] += -0.3 * r[:, 4]
    assert_close(meas.readings(model), r)
    d = rng.uniform(-0.01, 0.01, 6)  # offsets of the model angles
    e = meas.reading_offsets(d)  # what the controller's encoders must add
    corrected = r + e
    again = corrected.copy()
    again[:, 2] += corrected[:, 1]
    again[:, 5] += -0.3 * corrected[:, 4]
    assert_close(again, model + d)
    assert e[2] == pytest.approx(d[2] - d[1])


def test_check_degenerate_v2_allows_missing_joints_and_base():
    meas = read(GOOD / "kr5_v2_rich.csv")
    check_degenerate(meas)
    keep = meas.kind != 1
    sub = meas.subset(keep)
    assert sub.n_sweeps == 4 and [sub.sweep_joint(s) for s in range(4)] == [0, 2, 3, 4]
    check_degenerate(sub)
    with pytest.raises(MeasurementFileError, match="'joint_a2' has no sweep"):
        check_degenerate(replace(sub, version=1))


# ----------------------------------------------------------------------------- writing


def _variants() -> dict[str, Measurements]:
    v1 = read(GOOD / "kr5_sweeps.csv")
    rich = read(GOOD / "kr5_v2_rich.csv")
    q = v1.q.copy()
    q[v1.sweep_rows(0), 0] = np.nan
    return {
        "rich": rich,  # targets, points only, two sweeps of a joint, a joint without, coupling, device
        "targets": read(GOOD / "kr5_v2_si.csv"),
        "points_only": replace(v1, q=q),
        "coupling": replace(v1, couplings=(Coupling(2, -1.0, 1),)),
        "device": replace(v1.subset(v1.kind != BASE), base_frame="device"),
    }


@pytest.mark.parametrize("units", [("m", "rad"), ("mm", "deg"), ("mm", "rad"), ("m", "deg")])
@pytest.mark.parametrize("name", ["rich", "targets", "points_only", "coupling", "device"])
def test_round_trip_of_every_variant(tmp_path, name, units):
    meas = _variants()[name]
    path = tmp_path / "m.csv"
    write_measurements(meas, path, units=units)
    assert path.read_text().startswith("# pincal-measurements v2\n")
    back = read(path, limit_tolerance=10.0)  # the coupled readings leave the limits
    assert back.units == units and back.version == 2
    assert_same(back, meas, rtol=0 if units == ("m", "rad") and not meas.couplings else 1e-12)


def test_v1_value_is_written_as_v1_byte_for_byte(tmp_path):
    meas = read(GOOD / "kr5_sweeps.csv")
    path = tmp_path / "m.csv"
    write_measurements(meas, path)
    text = path.read_text()
    lines = text.splitlines()
    assert lines[0] == "# pincal-measurements v1" and lines[3] == corpus.HEADER
    # The rows as version 1 wrote them: repr of each float, empty joint cells on base rows.
    assert lines[4] == "base,,,,,,," + ",".join(repr(v) for v in meas.points[0].tolist())
    row = meas.sweep_rows(0)[0]
    assert lines[4 + row] == ",".join(
        ["joint_a1", *map(repr, meas.q[row].tolist()), *map(repr, meas.points[row].tolist())])
    write_measurements(meas, tmp_path / "v2.csv", version=2)
    assert_same(read(tmp_path / "v2.csv"), meas)


def test_writer_refusals(tmp_path):
    rich = read(GOOD / "kr5_v2_rich.csv")
    with pytest.raises(ValueError, match="needs version 2"):
        write_measurements(rich, tmp_path / "a.csv", version=1)
    with pytest.raises(ValueError, match="directive"):
        write_measurements(rich, tmp_path / "b.csv", comments=("units: length=mm",))
    with pytest.raises(ValueError, match="units"):
        write_measurements(rich, tmp_path / "c.csv", units=("cm", "rad"))
    assert list(tmp_path.iterdir()) == []


def test_mm_written_as_repr_of_v_times_1e3(tmp_path):
    meas = read(GOOD / "kr5_sweeps.csv")
    path = tmp_path / "mm.csv"
    write_measurements(meas, path, units=("mm", "rad"))
    first = path.read_text().splitlines()[5]  # after the version, units, 2 comments, header
    assert first.endswith(",".join(repr(v * 1e3) for v in meas.points[0].tolist()))


def test_in_memory_defaults():
    kind = np.array([BASE, 0, 0, 0, 1, 1, 1, POSE, 1])
    meas = Measurements(("a", "b"), kind, np.zeros((9, 2)), np.zeros((9, 3)), np.zeros(9, dtype=int))
    np.testing.assert_array_equal(meas.sweep, [-1, 0, 0, 0, 1, 1, 1, -1, 1])
    np.testing.assert_array_equal(meas.target, [-1, 0, 0, 0, 0, 0, 0, 0, 0])
    assert meas.base_frame == "plane" and meas.n_targets == 1 and meas.version == 1
    assert not meas.needs_version_2()
    assert Measurements(("a", "b"), kind[1:4], np.zeros((3, 2)), np.zeros((3, 3)),
                        np.zeros(3, dtype=int)).needs_version_2()  # joint b has no sweep
