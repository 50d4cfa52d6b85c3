"""From plan to robot: the written campaign is safe, ordered, and reaches the predicted accuracy.

The oracles are independent of ``pincal.planning.collision``: the collision geometry
is rebuilt here from the URDF file with Pinocchio, the floor is checked on
the mesh vertices placed by Pinocchio (not by a coal half-space), and the
accuracy is that of calibrations of simulated measurements at the written
configurations, from a perturbed robot.
"""

from __future__ import annotations

import atexit
import contextlib
import csv
import functools
import io
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from helpers import DATA, robot
from pincal.cli import main
from pincal.measurements import BASE, POSE, Measurements
from pincal.pipeline import calibrate
from pincal.planning import plan_calibration, predict_campaign
from pincal.simulation import (
    CampaignPlan,
    perturb_robot,
    random_device_in_root,
    simulate,
    sweep_angles,
    truth_points,
)

MARGIN = np.deg2rad(2.0)
STEP = np.deg2rad(6.0)
POINTS = 12
FIXTURE = np.array([0.05, 0.03, 0.08])
FIXTURE_RADIUS = 0.05
NOISE = 1e-5
UR5_LOCK = (0.0, -90.0, 0.0, -90.0, 0.0, 0.0)
_TMP = Path(tempfile.mkdtemp(prefix="pincal-campaign-"))
atexit.register(shutil.rmtree, _TMP, ignore_errors=True)  # the plans are cached across tests; not left behind


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@functools.cache
def planned(name: str):
    """(rows (N, n) [rad], labels, stdout, program text or None) of `pincal plan --write-joints` for a robot."""
    joints = _TMP / f"{name}.csv"
    argv = ["plan", "--robot", name, "--points", str(POINTS), "--poses", "4", "--check-step", "6",
            "--candidates", "150", "--write-joints", str(joints), "--force"]
    program = None
    if name == "ur5":
        program = _TMP / "ur5.script"
        argv += ["--lock", ",".join(map(str, UR5_LOCK)), "--program", "urscript", "--program-out", str(program)]
    else:
        argv += ["--no-pose-table"]
    if name == "kr5":
        argv += ["--angle-unit", "deg"]
    code, out, err = _run(argv)
    assert code == 0, err
    with open(joints, newline="") as f:
        table = list(csv.reader(f))
    assert table[0] == ["sweep", *robot(name).joint_names]
    labels = [r[0] for r in table[1:]]
    q = np.array([[float(v) for v in r[1:]] for r in table[1:]])
    if name == "kr5":
        q = np.deg2rad(q)
    return q, labels, out, None if program is None else program.read_text()


@functools.cache
def planned_poses(name: str):
    """(rows (N, n) [rad], labels, stdout) of `pincal plan --no-sweep all --poses 10 --write-joints` (the UR5
    with its pose table)."""
    joints = _TMP / f"{name}_poses.csv"
    argv = ["plan", "--robot", name, "--no-sweep", "all", "--poses", "10", "--candidates", "150", "--check-step", "6",
            "--write-joints", str(joints), "--force"] + ([] if name == "ur5" else ["--no-pose-table"])
    code, out, err = _run(argv)
    assert code == 0, err
    with open(joints, newline="") as f:
        table = list(csv.reader(f))
    return np.array([[float(v) for v in r[1:]] for r in table[1:]]), [r[0] for r in table[1:]], out


# --------------------------------------------------------------------------- the independent oracle


class Oracle:
    """Self-collision and floor of one robot, from its URDF, built here."""

    def __init__(self, name: str, floor: float = 0.0):
        self.robot = r = robot(name)
        self.floor = floor
        self.geom = pin.buildGeomFromUrdf(r.model, str(r.urdf_path), pin.COLLISION, package_dirs=list(r.package_dirs))
        self.geom.addAllCollisionPairs()
        parents = r.model.parents
        home = r.full_configuration(np.clip(np.zeros(r.n_joints), r.lower, r.upper))
        data, gdata = r.model.createData(), pin.GeometryData(self.geom)
        pin.computeCollisions(r.model, data, self.geom, gdata, home, False)
        for k in reversed(range(len(self.geom.collisionPairs))):
            p = self.geom.collisionPairs[k]
            ja, jb = (self.geom.geometryObjects[i].parentJoint for i in (p.first, p.second))
            if ja == jb or parents[ja] == jb or parents[jb] == ja or gdata.collisionResults[k].isCollision():
                self.geom.removeCollisionPair(p)
        self.point_in_last = r.tip_placement().act(FIXTURE)

    def free(self, q: np.ndarray) -> bool:
        r = self.robot
        data, gdata = r.model.createData(), pin.GeometryData(self.geom)
        full = r.full_configuration(q)
        if pin.computeCollisions(r.model, data, self.geom, gdata, full, True):
            return False
        for k, obj in enumerate(self.geom.geometryObjects):
            if obj.parentJoint == 0:
                continue  # the base link stands on the floor
            g = obj.geometry
            local = g.vertices() if hasattr(g, "vertices") else np.array(
                [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * g.halfSide
            oMg = gdata.oMg[k]
            if np.min(local @ oMg.rotation[2] + oMg.translation[2]) < self.floor:
                return False
        fixture_z = r.chain().points(q[None], self.point_in_last)[0, 2]
        return fixture_z - FIXTURE_RADIUS >= self.floor


@functools.cache
def oracle(name: str) -> Oracle:
    return Oracle(name)


ROBOTS = ("kr5", "ur5", "panda")


@pytest.mark.parametrize("name", ROBOTS)
def test_every_written_configuration_is_safe(name):
    q, labels, _, _ = planned(name)
    r = robot(name)
    assert set(labels) <= {*r.joint_names, "pose"} and labels.count("pose") == 4
    assert np.all(q >= r.lower + MARGIN - 1e-9) and np.all(q <= r.upper - MARGIN + 1e-9)
    bad = [i for i, qi in enumerate(q) if not oracle(name).free(qi)]
    assert not bad, f"rows in contact: {bad}"


@pytest.mark.parametrize("name", ROBOTS)
def test_every_pose_of_a_campaign_of_poses_is_safe_and_reachable(name):
    """--no-sweep all: poses alone, each inside the margin, free, and its straight move from the start
    configuration free (the oracle along the move, at the spacing checked)."""
    q, labels, out = planned_poses(name)
    r = robot(name)
    assert labels == ["pose"] * 10 and "0 sweep, 10 pose" in out
    assert np.all(q >= r.lower + MARGIN - 1e-9) and np.all(q <= r.upper - MARGIN + 1e-9)
    start = np.deg2rad([float(v) for v in re.search(r"start configuration \(no sweep\): \(([^)]*)\)", out)
                        .group(1).split(",")])
    assert oracle(name).free(start)
    for i, qi in enumerate(q):
        assert oracle(name).free(qi), f"pose {i + 1} in contact"
        count = int(np.ceil(np.max(np.abs(qi - start)) / STEP))
        for t in np.linspace(0, 1, count + 1)[1:-1]:
            assert oracle(name).free(start + t * (qi - start)), f"the move to pose {i + 1} in contact"


def test_the_pose_table_counts_the_campaigns_own_poses_first():
    _, _, out = planned_poses("ur5")
    campaign = float(re.search(r"predicted RMS error: ([0-9.eE+-]+) mm for this campaign", out).group(1))
    table = dict(re.findall(r"^\s+(\d+) poses: (\S+)", out, re.M))
    assert table["0"] == "not" and float(table["10"]) == campaign
    assert campaign > float(table["30"]) > float(table["100"])
    assert "chosen for observability (greedy D-optimal) among 150 random free configurations" in out


@pytest.mark.parametrize("argv,words", [
    (["--no-sweep", "all"], "--no-sweep: a joint without a sweep is identified from poses; give --poses N"),
    (["--no-sweep", "joint_a9", "--poses", "3"], "--no-sweep: 'joint_a9' is neither a chain joint"),
    (["--poses", "3", "--candidates", "0"], "--candidates 0: must be positive"),
])
def test_bad_pose_options_exit_2(tmp_path, argv, words):
    code, out, err = _run(["plan", "--robot", "kr5", "--write-joints", str(tmp_path / "j.csv"), *argv])
    assert code == 2 and len(err.strip().splitlines()) == 1 and words in err, err
    assert not list(tmp_path.iterdir())


def test_the_oracle_can_fail():
    """Configurations the oracle refuses: below the floor, and folded into itself."""
    ur5 = oracle("ur5")
    assert not ur5.free(np.zeros(6))  # the tool points down at shoulder height: into the floor
    assert ur5.free(np.deg2rad(UR5_LOCK))
    assert not ur5.free(np.deg2rad([0, -90, 0, -260, 0, 0]))  # the wrist folded onto the forearm
    assert not Oracle("ur5", floor=1.5).free(np.deg2rad(UR5_LOCK))


@pytest.mark.parametrize("name", ROBOTS)
def test_the_campaign_is_ordered(name):
    q, labels, out, _ = planned(name)
    r = robot(name)
    blocks = [labels[0]]
    for a, b in zip(labels, labels[1:]):
        if b != a or b == "pose":
            blocks.append(b)
    sweeps = [b for b in blocks if b != "pose"]
    assert sorted(sweeps) == sorted(r.joint_names), "each sweep is one run of rows"
    assert blocks[len(sweeps):] == ["pose"] * 4, "sweeps first, then the poses"
    for j, joint in enumerate(r.joint_names):
        rows = np.flatnonzero(np.array(labels) == joint)
        steps = np.diff(q[rows, j])
        planned_readings = sweep_angles(r.lower[j], r.upper[j], POINTS)
        assert np.all(steps > 0) or np.all(steps < 0), "a sweep runs one way"
        assert np.max(np.abs(steps)) <= np.max(np.diff(planned_readings)) + MARGIN + 1e-9
        others = np.delete(q[rows], j, axis=1)
        assert np.ptp(others, axis=0).max() == 0.0, "the other joints stay locked"
    # Every move between consecutive rows is free, checked at the same spacing,
    # except those the summary names as to be driven through the lock configuration.
    blocked = {int(m) - 1 for m in re.findall(r"^row (\d+) \(", out, re.M)}
    for i in range(1, len(q)):
        if i in blocked:
            continue
        count = int(np.ceil(np.max(np.abs(q[i] - q[i - 1])) / STEP))
        for t in np.linspace(0, 1, count + 1)[1:-1]:
            assert oracle(name).free(q[i - 1] + t * (q[i] - q[i - 1])), f"move to row {i + 1} in contact"
    # Shorter than the naive order (chain order, each sweep ascending, then the poses).
    lab = np.array(labels)
    naive = np.vstack([q[lab == joint][np.argsort(q[lab == joint][:, j])] for j, joint in enumerate(r.joint_names)]
                      + [q[lab == "pose"]])

    def travel(rows):
        return np.abs(np.diff(rows, axis=0)).max(axis=1).sum()

    assert travel(q) <= travel(naive) + 1e-9


def _measure(truth, q, rng, noise):
    """Simulated measurements of the truth at readings q: base points, sweeps and poses, device anywhere."""
    n = truth.n_joints
    point_in_last = truth.tip_placement().act(FIXTURE)
    kind = np.array([POSE if k < 0 else k for k in q[1]])
    radius, angle = rng.uniform(0.25, 0.6, 36), rng.uniform(-np.pi, np.pi, 36)
    base = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(36)])
    root = np.vstack([base, truth.chain().points(q[0], point_in_last)])
    device = random_device_in_root(rng)
    points = (root - device[:3, 3]) @ device[:3, :3] + rng.uniform(-noise, noise, root.shape)
    return Measurements(
        truth.joint_names, np.concatenate([np.full(36, BASE), kind]),
        np.vstack([np.full((36, n), np.nan), q[0]]), points, np.zeros(len(points), dtype=int),
    ), point_in_last


@pytest.mark.filterwarnings("ignore::pincal.errors.PincalWarning")  # short sweeps, by design of the test
@pytest.mark.parametrize("name", ROBOTS)
def test_the_written_campaign_reaches_its_predicted_accuracy(name):
    q, labels, out, _ = planned(name)
    nominal = robot(name)
    predicted = float(re.search(r"random configurations: RMS ([0-9.eE+-]+) mm", out).group(1)) * 1e-3
    index = {n: j for j, n in enumerate(nominal.joint_names)}
    kind = np.array([index.get(label, POSE) for label in labels])
    q_eval = np.random.default_rng(99).uniform(nominal.lower, nominal.upper, (300, nominal.n_joints))
    errors = []
    for seed in range(4):
        truth, _ = perturb_robot(nominal, seed=10 + seed)
        meas, point_in_last = _measure(truth, (q, kind), np.random.default_rng(20 + seed), NOISE)
        cal = calibrate(meas, nominal, noise=NOISE, reject_outliers=False)
        errors.append(np.mean(np.sum((cal.predict(q_eval) - truth_points(truth, point_in_last, cal, q_eval)) ** 2, 1)))
    ratio = np.sqrt(np.mean(errors)) / predicted
    assert 0.7 <= ratio <= 1.4, f"measured / predicted RMS = {ratio:.3f}"


def test_predict_campaign_is_plan_calibration_for_the_plans_own_rows():
    nominal = robot("kr5")
    plan = CampaignPlan(points=10, base_points=20)
    lock = plan.lock_configuration(nominal)
    rows, kind = [], []
    for j in range(nominal.n_joints):
        a = sweep_angles(nominal.lower[j], nominal.upper[j], plan.points, plan.arc, lock[j])
        block = np.tile(lock, (len(a), 1))
        block[:, j] = a
        rows.append(block)
        kind.append(np.full(len(a), j))
    mine = predict_campaign(nominal, np.vstack(rows), np.concatenate(kind), plan, 1e-4, seed=2, n_eval=200)
    theirs = plan_calibration(nominal, plan, 1e-4, seed=2, n_eval=200)
    assert mine.predicted_rms == pytest.approx(theirs.predicted_rms, rel=1e-9)
    assert mine.rows == theirs.rows == len(simulate(nominal, plan).measurements)
    with pytest.raises(ValueError):
        predict_campaign(nominal, np.vstack(rows), np.zeros(3, dtype=int), plan, 1e-4)


def test_poses_pay_on_the_linearised_bound():
    _, _, out, _ = planned("ur5")
    rms = {int(c): float(v) for c, v in re.findall(r"^\s+(\d+) poses: ([0-9.eE+-]+) mm", out, re.M)}
    assert sorted(rms) == [0, 10, 30, 100]
    assert rms[0] > rms[10] > rms[30] > rms[100]
    assert rms[30] < 0.6 * rms[0]
    assert "base-plane points are measured by the device" in out


def test_urscript_visits_every_row_and_has_the_hook():
    q, labels, _, program = planned("ur5")
    moves = re.findall(r"^\s*movej\(\[([^\]]*)\], a=[0-9.]+, v=[0-9.]+\)\s*# row (\d+): (\S+)$", program, re.M)
    assert len(moves) == len(q)
    assert np.array_equal(np.array([[float(v) for v in m[0].split(",")] for m in moves]), q)
    assert [int(m[1]) for m in moves] == list(range(1, len(q) + 1)) and [m[2] for m in moves] == labels
    assert program.count("measure_point(") == len(q) + 1  # the calls and the definition
    assert re.search(r"^\s*def measure_point\(i\):\n(\s*#.*\n)*\s*textmsg\(", program, re.M)
    assert "replace" in program.lower() and "tracker" in program
    assert program.count("sleep(1.0)") == len(q)
    assert program.startswith("def pincal_campaign():") and program.rstrip().endswith("end")


def test_urscript_refused_for_other_robots(tmp_path):
    code, out, err = _run(["plan", "--robot", "kr5", "--write-joints", str(tmp_path / "j.csv"),
                           "--program", "urscript", "--program-out", str(tmp_path / "p.script")])
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Universal Robots" in err
    assert not list(tmp_path.iterdir())


def test_a_lock_in_collision_is_refused(tmp_path):
    """An explicit --lock is never replaced (without one, tests/planning/test_lock.py)."""
    code, out, err = _run(["plan", "--robot", "ur5", "--lock", "zero", "--write-joints", str(tmp_path / "j.csv")])
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "lock configuration" in err and "floor" in err
    assert not list(tmp_path.iterdir())


def test_the_floor_height_counts():
    """A robot on a 0.3 m pedestal (floor at z = -0.3) keeps rows that a floor at its base plane forbids."""
    from pincal.planning.campaign import plan_campaign
    from pincal.planning.collision import build_collision_checker

    ur5 = robot("ur5")
    plan = CampaignPlan(points=8, lock=tuple(np.deg2rad(UR5_LOCK)))
    step = np.deg2rad(10.0)
    base = plan_campaign(ur5, plan, build_collision_checker(ur5, 0.0, FIXTURE, FIXTURE_RADIUS), step=step)
    pedestal = plan_campaign(ur5, plan, build_collision_checker(ur5, -0.3, FIXTURE, FIXTURE_RADIUS), step=step)
    assert len(pedestal) > len(base) and len(pedestal.dropped) < len(base.dropped)
    assert pedestal.floor == -0.3 and any("pincal_floor" in d.reason for d in base.dropped)
    assert all(Oracle("ur5", floor=-0.3).free(q) for q in pedestal.q)
    assert all(oracle("ur5").free(q) for q in base.q)
    assert not all(oracle("ur5").free(q) for q in pedestal.q)


@pytest.mark.parametrize("name", ("kr5", "panda"))
def test_pincal_join_reads_the_joint_file(name):
    from pincal.measurements.join import read_joint_log

    q, labels, _, _ = planned(name)
    log = read_joint_log(_TMP / f"{name}.csv", robot(name).joint_names)
    assert list(log.sweeps) == labels
    written = np.deg2rad(log.angles) if name == "kr5" else log.angles
    assert np.array_equal(written, q)


def test_a_dh_table_robot_stands_on_its_first_link(tmp_path):
    """A DH table's URDF has link cylinders reaching the base plane on joint 1 (vertical): left out of the
    floor check, as the height of nothing joint 1 carries changes; every other link is still checked."""
    from pincal.planning.collision import FLOOR, build_collision_checker
    from pincal.robot.dh_table import load_robot_from_dh

    dh = load_robot_from_dh(DATA / "dh" / "ur5_classic.csv", "classic",
                            out_urdf=tmp_path / "nominal.urdf")
    checker = build_collision_checker(dh, 0.0, FIXTURE, FIXTURE_RADIUS)
    under = [a for a, b in checker.removed_pairs if b == FLOOR]
    assert under and all(
        dh.model.names[checker.geometry.geometryObjects[checker.geometry.getGeometryId(a)].parentJoint]
        == dh.joint_names[0] for a in under)
    assert {"link_2_0", "link_6_0", "pincal_fixture"} <= set(checker.floor_objects)
    assert checker.is_free(np.deg2rad(UR5_LOCK)) and not checker.is_free(np.zeros(6))


def test_joint_file_in_degrees_writes_round_readings_round(tmp_path):
    """The README's UR5 plan in degrees: readings within 1e-9° of whole degrees are written as whole
    degrees (``-10``, not ``-9.99999999999999``)."""
    from pincal.measurements.join import read_joint_log
    from pincal.planning.campaign import write_joints

    joints = tmp_path / "joints.csv"
    code, _, err = _run(["plan", "--robot", "ur5", "--lock", ",".join(map(str, UR5_LOCK)), "--points", "36",
                         "--noise", "0.05", "--no-pose-table", "--write-joints", str(joints), "--angle-unit", "deg"])
    assert code == 0, err
    cells = [row.split(",")[1:] for row in joints.read_text().splitlines()[1:]]
    values = read_joint_log(joints, robot("ur5").joint_names).angles
    whole = np.abs(values - np.round(values)) < 1e-9
    assert whole.sum() > len(cells)  # the locks and most sweep steps are whole degrees
    written = [cell for row, flags in zip(cells, whole) for cell, is_whole in zip(row, flags) if is_whole]
    assert written == [str(int(v)) for v in np.round(values[whole])]
    with pytest.raises(ValueError, match="unknown angle unit"):
        write_joints(tmp_path / "x.csv", None, angle_unit="grad")
