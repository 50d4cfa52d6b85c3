"""Result folders and programs for the compensation tests.

``nominal_result``: the nominal robot as its own "calibration" (calibrated.urdf = the nominal
chain with a measured point frame; report.json with a device registration), on which a
compensation must change nothing. ``calibrated_result``: a perturbed robot calibrated from a
simulated campaign (``pincal.calibrate``, ``write_outputs``), with its truth. Programs of each
format are written from configurations, their poses from Pinocchio's forward kinematics.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from pincal import calibrate, write_outputs
from pincal.exports.urdf import write_chain_urdf
from pincal.robot.model import Robot
from pincal.simulation import CampaignPlan, SimulatedCampaign, perturb_robot, simulate
from pincal.simulation.simulate import DEFAULT_FIXTURE

from . import robot

#: A device registration that is not the identity: a turn about a tilted axis, metres away.
DEVICE_POSE_OF_BASE = np.eye(4)
DEVICE_POSE_OF_BASE[:3, :3] = pin.exp3(np.array([0.3, -0.2, 1.1]))
DEVICE_POSE_OF_BASE[:3, 3] = [2.5, -1.0, 0.4]


class SinusoidalJointMap:
    """A joint error of the kind a later model brings: angle = reading + a sin(reading + phase)."""

    def __init__(self, n: int, amplitude: float = 2e-3):
        self.amplitude, self.phase = amplitude, np.linspace(0.3, 2.0, n)

    def angles(self, readings):
        return readings + self.amplitude * np.sin(readings + self.phase)

    def jacobian(self, readings):
        return np.diag(1 + self.amplitude * np.cos(readings + self.phase))


def nominal_result(folder: Path, name: str) -> Path:
    """A result folder whose calibrated robot is the nominal ``name`` itself."""
    nominal = robot(name)
    folder.mkdir(parents=True, exist_ok=True)
    point = nominal.tip_placement().act(DEFAULT_FIXTURE)
    write_chain_urdf(nominal, nominal.chain(), folder / "calibrated.urdf", point_in_last=point)
    report = {
        "format": "pincal-report v2", "robot": name, "urdf": str(nominal.source_path),
        "targets_in_last_link_m": {"measured_point": [float(v) for v in point]},
        "device_pose_of_base": DEVICE_POSE_OF_BASE.tolist(), "couplings": [],
        "encoder_offsets_rad": {j: 0.0 for j in nominal.joint_names}, "tip_frame": {"link": nominal.tip_frame},
    }
    (folder / "report.json").write_text(json.dumps(report, indent=1))
    return folder


@dataclass(frozen=True, eq=False)
class CalibratedCase:
    """A perturbed robot (the truth), its campaign, and the result folder of its calibration."""

    folder: Path
    nominal: Robot
    truth: Robot
    campaign: SimulatedCampaign
    calibration: object

    def truth_points_in_device(self, readings: np.ndarray) -> np.ndarray:
        """(N, 3) the truth's measured point at ``readings`` (N, n), in the device frame [m]."""
        root = self.truth.chain().points(readings, self.campaign.point_in_last)
        pose = self.campaign.device_in_root
        return (root - pose[:3, 3]) @ pose[:3, :3]


def calibrated_result(folder: Path, name: str, seed: int = 1, plan: CampaignPlan | None = None) -> CalibratedCase:
    """Calibrate a perturbed ``name`` from a simulated campaign and write its result folder."""
    nominal = robot(name)
    truth, _ = perturb_robot(nominal, seed=seed)
    campaign = simulate(truth, plan or CampaignPlan(noise=1e-5, poses=30), seed=seed + 1)
    cal = calibrate(campaign.measurements, nominal)
    folder.mkdir(parents=True, exist_ok=True)
    write_outputs(cal, folder)
    return CalibratedCase(folder, nominal, truth, campaign, cal)


def configurations(name: str, count: int, seed: int = 0, shrink: float = 0.7, clear: float = 5.0) -> np.ndarray:
    """(count, n) random readings inside ``shrink`` of the limits (and of ±180°), each at least
    ``clear`` degrees from a singular configuration of the tool0 pose [rad]."""
    from pincal.compensation import Arm, LinearJointMap, singularity_distance

    nominal = robot(name)
    arm = Arm(nominal, LinearJointMap.of_couplings((), nominal.n_joints))
    tcp = arm.frame_in_last("tool0")
    rng = np.random.default_rng(seed)
    lower, upper = np.maximum(nominal.lower, -np.pi) * shrink, np.minimum(nominal.upper, np.pi) * shrink
    out = []
    while len(out) < count:
        q = rng.uniform(lower, upper)
        if singularity_distance(arm, q, tcp) >= np.deg2rad(clear):
            out.append(q)
    return np.array(out)


def path_configurations(name: str, count: int, seed: int = 0, step: float = 12.0, clear: float = 5.0) -> np.ndarray:
    """(count, n) a random walk of readings [rad], steps of up to ``step`` degrees a joint, as a program's
    consecutive targets are; each at least ``clear`` degrees from a singular configuration."""
    from pincal.compensation import Arm, LinearJointMap, singularity_distance

    nominal = robot(name)
    arm = Arm(nominal, LinearJointMap.of_couplings((), nominal.n_joints))
    tcp = arm.frame_in_last("tool0")
    rng = np.random.default_rng(seed)
    lower, upper = np.maximum(nominal.lower, -np.pi) * 0.7, np.minimum(nominal.upper, np.pi) * 0.7
    out = [configurations(name, 1, seed, clear=clear)[0]]
    while len(out) < count:
        q = np.clip(out[-1] + rng.uniform(-1, 1, nominal.n_joints) * np.deg2rad(step), lower, upper)
        if singularity_distance(arm, q, tcp) >= np.deg2rad(clear):
            out.append(q)
    return np.array(out)


def frame_poses(model_robot: Robot, frame: str, q: np.ndarray, in_frame: str | None = None) -> np.ndarray:
    """(N, 4, 4) the placement of URDF frame ``frame`` at readings ``q`` (N, n), in the root frame
    or in the frame ``in_frame`` (Pinocchio's forward kinematics: the oracle)."""
    model = model_robot.model
    data = model.createData()
    out = []
    for qi in np.atleast_2d(q):
        pin.framesForwardKinematics(model, data, model_robot.full_configuration(qi))
        placement = data.oMf[model.getFrameId(frame)]
        if in_frame is not None:
            placement = data.oMf[model.getFrameId(in_frame)].inverse() * placement
        out.append(placement.homogeneous)
    return np.array(out)


def _numbers(values, decimals: int) -> str:
    return ", ".join(f"{v:.{decimals}f}" for v in values)


def urscript_program(name: str, q: np.ndarray, tcp_offset: np.ndarray | None = None) -> str:
    """A URScript program of every kind pincal rewrites, its targets from configurations ``q``
    (K >= 6, n): joint moves, pose moves, pose variables, a servoj; besides them what it keeps
    (a set_tcp, a pose_trans offset, a string, a comment, a movec)."""
    nominal = robot(name)
    offset = np.eye(4) if tcp_offset is None else tcp_offset
    poses = frame_poses(nominal, "tool0", q, in_frame="base") @ offset
    p = [f"p[{_numbers(np.r_[m[:3, 3], pin.log3(m[:3, :3])], 6)}]" for m in poses]
    tcp = np.r_[offset[:3, 3], pin.log3(offset[:3, :3])]
    return "\n".join([
        "def pick_and_place():",
        "  # a cell program: the moves pincal rewrites and what it keeps",
        f"  set_tcp(p[{_numbers(tcp, 6)}])",
        f"  home = [{_numbers(q[0], 6)}]",
        f"  approach = {p[1]}",
        "  lift = p[0.0, 0.0, -0.05, 0.0, 0.0, 0.0]  # an offset, not a target",
        '  textmsg("going to p[1, 2, 3, 4, 5, 6]")',
        "  movej(home, a=1.2, v=0.5)",
        "  movel(approach, a=0.5, v=0.1)",
        "  movel(pose_trans(approach, lift), a=0.5, v=0.1)",
        f"  movel({p[2]}, a=0.5, v=0.1)",
        f"  movep({p[3]}, a=0.5, v=0.1, r=0.01)",
        f"  servoj([{_numbers(q[4], 6)}], t=0.008)",
        f"  movej([{_numbers(q[5], 6)}], a=1.2, v=0.5)  # last",
        *[f"  movej({p[k]}, a=1.2, v=0.5)" for k in range(6, len(q))],
        "end",
        "",
    ])


def krl_program(q: np.ndarray, name: str = "cell") -> tuple[str, str]:
    """A KRL ``.src`` and ``.dat`` for the KR5, targets from configurations ``q`` (K >= 5, 6): an
    inline axis move, points of the .dat (E6POS with S and T, FRAME, E6AXIS), an inline Cartesian
    move, a relative move, folds and comments."""
    from pincal.compensation.kuka import abc_near, status_turn
    from pincal.compensation.model import Arm, LinearJointMap

    nominal = robot("kr5")
    arm = Arm(nominal, LinearJointMap.of_couplings((), 6))
    poses = frame_poses(nominal, "tool0", q, in_frame="base")

    def cartesian(m, flags=None):
        xyz, abc = m[:3, 3] * 1e3, abc_near(m[:3, :3])
        text = ",".join(f"{k} {v:.3f}" for k, v in zip("XYZABC", np.r_[xyz, abc]))
        return text + (",S {},T {}".format(*flags) if flags else "")

    axes = lambda qi: ", ".join(f"A{i + 1} {v:.4f}" for i, v in enumerate(np.rad2deg(qi)))  # noqa: E731
    src = "\n".join([
        "&ACCESS RVP", "&REL 1", f"DEF {name}( )", ";FOLD INI", "  ;FOLD BASISTECH INI", "  ;ENDFOLD", ";ENDFOLD",
        "", f"PTP {{{axes(q[0])}}}  ; start",
        ";FOLD PTP P1 Vel=100 % PDAT1 Tool[1] Base[0];%{PE}%R 8.3.31,%MKUKATPBASIS,%CMOVE,%VPTP,%P 1:PTP",
        "PTP XP1", ";ENDFOLD",
        "LIN XP2 C_DIS", "LIN_REL {Z 50}", f"LIN {{{cartesian(poses[3])}}}",
        "PTP XP4", "PTP XP1", "PTP $POS_ACT", "END", "",
    ])
    dat = "\n".join([
        "&ACCESS RVP", "&REL 1", f"DEFDAT  {name}", ";FOLD EXTERNAL DECLARATIONS;%{PE}", ";ENDFOLD",
        f"DECL E6POS XP1={{{cartesian(poses[1], status_turn(arm, q[1]))},E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}}",
        'DECL FDAT FP1={TOOL_NO 1,BASE_NO 0,IPO_FRAME #BASE,POINT2[] " "}',
        f"DECL FRAME XP2={{{cartesian(poses[2])}}}",
        f"DECL E6AXIS XP4={{{axes(q[4])},E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}}",
        "DECL PDAT PPDAT1={VEL 100.000,ACC 100.000,APO_DIST 100.000}", "ENDDAT", "",
    ])
    return src, dat
