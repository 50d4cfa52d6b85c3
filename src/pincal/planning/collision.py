"""Is a configuration safe to drive? Self-collision and floor, from the URDF's collision geometry.

The URDF's ``<collision>`` geometry is loaded into a Pinocchio
``GeometryModel`` (coal does the geometry). Two more objects join it:

- the floor, a half-space ``z <= floor`` [m, robot root frame], fixed to the
  root. Every geometry except those fixed to the root (the base link) must
  stay clear of it; since coal tests the whole mesh against the half-space,
  this is the lowest point of every collision mesh above the floor;
- a ball of radius ``fixture_radius`` around the measured point (tracker nest,
  probe), carried by the last chain joint, which must stay above the floor too.

Self-collision pairs are all pairs of link geometries except:

- pairs on the same joint or on adjacent joints (parent and child), whose
  meshes touch at the shared joint by construction: their contact says
  nothing about the configuration;
- pairs already in contact at the reference configuration (zero readings,
  clipped into the limits). The robot stands there by design, so a contact
  there is an artefact of conservative meshes (e.g. a cable guard that
  reaches into the next-but-one link), and would otherwise reject everything.

Likewise, a geometry carried only by joints turning about the root's vertical
(the first link of most arms) keeps its height in every configuration: if it
reaches under the floor at the reference configuration it does so always (the
robot's mounting, e.g. a DH table's link cylinders), and it is left out of the
floor check.
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin
from lxml import etree

from ..errors import PincalError
from ..geometry.kinematics import REVOLUTE_AXES
from ..robot.load import parse_urdf_xml
from ..robot.model import Robot

__all__ = ["CollisionChecker", "UnsafeConfigurationError", "build_collision_checker", "interpolate"]

#: Name of the floor object in the geometry model.
FLOOR = "pincal_floor"
#: Name of the fixture ball in the geometry model.
FIXTURE = "pincal_fixture"


class UnsafeConfigurationError(PincalError):
    """A configuration the campaign needs is in contact (self, or floor).

    Attributes:
        what: Which configuration, in words (e.g. "the lock configuration").
        q: (n,) its readings [rad].
        contacts: ((geometry, geometry), ...) the pairs in contact.
    """

    def __init__(self, what: str, q: np.ndarray, contacts: tuple[tuple[str, str], ...]):
        self.what = what
        self.q = np.asarray(q, dtype=float).copy()
        self.contacts = tuple(contacts)
        deg = ", ".join(f"{v:.4g}" for v in np.rad2deg(self.q))
        touching = "; ".join(f"{a} touches {b}" for a, b in self.contacts) or "blocked"
        super().__init__(f"{what} ({deg}) deg is not free: {touching}")


def interpolate(qa: np.ndarray, qb: np.ndarray, step: float) -> np.ndarray:
    """(k, n) configurations from ``qa`` to ``qb`` (both included), joint steps at most ``step`` [rad]."""
    qa, qb = np.asarray(qa, dtype=float), np.asarray(qb, dtype=float)
    count = max(1, int(np.ceil(np.max(np.abs(qb - qa)) / step)))
    t = np.linspace(0.0, 1.0, count + 1)[:, None]
    return qa + t * (qb - qa)


@dataclass(frozen=True, eq=False)
class CollisionChecker:
    """Collision queries on one robot.

    Attributes:
        robot: The robot.
        geometry: The collision ``GeometryModel``: URDF geometry, floor, fixture ball.
        floor: Height of the floor plane in the root frame [m].
        fixture_radius: Radius of the ball around the measured point [m].
        self_pairs: ((geometry name, geometry name), ...) self-collision pairs checked.
        removed_pairs: Same, the pairs left out because in contact at the reference configuration
            (with the floor: geometries whose height no joint changes).
        floor_objects: Names of the geometries checked against the floor.
    """

    robot: Robot
    geometry: pin.GeometryModel
    floor: float
    fixture_radius: float
    self_pairs: tuple[tuple[str, str], ...]
    removed_pairs: tuple[tuple[str, str], ...]
    floor_objects: tuple[str, ...]

    def collisions(self, q: np.ndarray) -> tuple[tuple[str, str], ...]:
        """The pairs in contact at chain readings ``q`` (n,) [rad]; empty if the configuration is free."""
        data = pin.Data(self.robot.model)
        gdata = pin.GeometryData(self.geometry)
        pin.computeCollisions(self.robot.model, data, self.geometry, gdata,
                              self.robot.full_configuration(np.asarray(q, dtype=float)), False)
        out = []
        for k, pair in enumerate(self.geometry.collisionPairs):
            if gdata.collisionResults[k].isCollision():
                out.append((self.geometry.geometryObjects[pair.first].name,
                            self.geometry.geometryObjects[pair.second].name))
        return tuple(out)

    def is_free(self, q: np.ndarray) -> bool:
        """Whether chain readings ``q`` (n,) [rad] are free of self-collision and above the floor."""
        data = pin.Data(self.robot.model)
        gdata = pin.GeometryData(self.geometry)
        return not pin.computeCollisions(self.robot.model, data, self.geometry, gdata,
                                         self.robot.full_configuration(np.asarray(q, dtype=float)), True)

    def path_free(self, qa: np.ndarray, qb: np.ndarray, step: float = np.deg2rad(2.0)) -> bool:
        """Whether the joint-space straight move ``qa`` → ``qb`` is free at ``step`` [rad] spacing."""
        return all(self.is_free(q) for q in interpolate(qa, qb, step)[1:])

    def first_blocked(self, qa: np.ndarray, qb: np.ndarray, step: float = np.deg2rad(2.0)) -> np.ndarray | None:
        """The first configuration in contact on the move ``qa`` → ``qb``, or ``None``."""
        for q in interpolate(qa, qb, step)[1:]:
            if not self.is_free(q):
                return q
        return None


def _geometry_model(robot: Robot) -> pin.GeometryModel:
    xml = etree.tostring(parse_urdf_xml(robot.urdf_path), encoding="unicode")
    return pin.buildGeomFromUrdfString(robot.model, xml, pin.COLLISION, package_dirs=list(robot.package_dirs))


def _turns_about_vertical_only(model: pin.Model, data: pin.Data, joint: int) -> bool:
    """Whether every joint from the root to ``joint`` is revolute about the root's z axis
    (placements in ``data`` computed): then nothing it carries changes height."""
    while joint > 0:
        axis = REVOLUTE_AXES.get(model.joints[joint].shortname())
        if axis is None or abs(data.oMi[joint].rotation[2] @ np.array(axis)) < 1.0 - 1e-9:
            return False
        joint = model.parents[joint]
    return True


def _adjacent(model: pin.Model, ja: int, jb: int) -> bool:
    return ja == jb or model.parents[ja] == jb or model.parents[jb] == ja


def build_collision_checker(
    robot: Robot,
    floor: float = 0.0,
    fixture: np.ndarray | None = None,
    fixture_radius: float = 0.05,
) -> CollisionChecker:
    """The collision queries of ``robot`` with a floor at ``floor`` [m] and a ball at the fixture.

    Args:
        robot: The robot (its URDF's ``<collision>`` elements are loaded).
        floor: Height of the floor in the root frame [m]; 0 is the base plane.
        fixture: (3,) measured point in the tip frame [m]; ``None``: no ball.
        fixture_radius: Radius of the ball around it [m].
    """
    model = robot.model
    geom = _geometry_model(robot)
    reference = np.clip(np.zeros(robot.n_joints), robot.lower, robot.upper)
    data = pin.Data(model)
    kept, removed = _self_pairs(robot, geom, data, reference)
    floor_objects, under = _floor_pairs(robot, geom, data, reference, floor, len(kept))
    if fixture is not None:
        last = robot.joint_ids[-1]
        at = robot.tip_placement().act(np.asarray(fixture, dtype=float))
        ball = geom.addGeometryObject(pin.GeometryObject(
            FIXTURE, last, robot.tip_frame_id,
            pin.SE3(np.eye(3), at), coal.Sphere(float(fixture_radius))))
        geom.addCollisionPair(pin.CollisionPair(ball, geom.getGeometryId(FLOOR)))
        floor_objects.append(FIXTURE)
    return CollisionChecker(
        robot=robot, geometry=geom, floor=float(floor), fixture_radius=float(fixture_radius),
        self_pairs=tuple(n for _, n in kept), removed_pairs=tuple(n for _, n in removed) + tuple(under),
        floor_objects=tuple(floor_objects),
    )


def _self_pairs(robot: Robot, geom, data, reference: np.ndarray) -> tuple[list, list]:
    """Add every pair of non-adjacent links to ``geom`` but those in contact at the ``reference``
    readings (mesh artefacts, the mounting: see the module docstring); returns
    ((pair, names) kept, (pair, names) left out)."""
    model = robot.model
    links = list(range(geom.ngeoms))
    for a in links:
        for b in links[a + 1:]:
            ja, jb = geom.geometryObjects[a].parentJoint, geom.geometryObjects[b].parentJoint
            if not _adjacent(model, ja, jb):
                geom.addCollisionPair(pin.CollisionPair(a, b))
    gdata = pin.GeometryData(geom)
    pin.computeCollisions(model, data, geom, gdata, robot.full_configuration(reference), False)
    removed, kept = [], []
    for k, pair in enumerate(geom.collisionPairs):
        names = (geom.geometryObjects[pair.first].name, geom.geometryObjects[pair.second].name)
        (removed if gdata.collisionResults[k].isCollision() else kept).append((pair, names))
    geom.removeAllCollisionPairs()
    for pair, _ in kept:
        geom.addCollisionPair(pair)
    return kept, removed


def _floor_pairs(robot: Robot, geom, data, reference: np.ndarray, floor: float, n_self: int
                 ) -> tuple[list[str], list[tuple[str, str]]]:
    """Add the floor (a half-space at height ``floor`` [m]) and its pairs with every moving link
    to ``geom`` (after its ``n_self`` self pairs); returns (the links checked against it, the
    (link, floor) pairs left out: a link only vertical axes carry, touching the floor at the
    reference readings, always does: the mounting)."""
    model = robot.model
    floor_id = geom.addGeometryObject(pin.GeometryObject(
        FLOOR, 0, 0, pin.SE3.Identity(), coal.Halfspace(np.array([0.0, 0.0, 1.0]), float(floor))))
    for a in range(floor_id):
        if geom.geometryObjects[a].parentJoint != 0:  # the base link stands on the floor
            geom.addCollisionPair(pin.CollisionPair(a, floor_id))
    gdata = pin.GeometryData(geom)
    pin.computeCollisions(model, data, geom, gdata, robot.full_configuration(reference), False)
    floor_objects, under = [], []
    for k in reversed(range(n_self, len(geom.collisionPairs))):
        pair = geom.collisionPairs[k]
        obj = geom.geometryObjects[pair.first]
        if gdata.collisionResults[k].isCollision() and _turns_about_vertical_only(model, data, obj.parentJoint):
            geom.removeCollisionPair(pair)
            under.append((obj.name, FLOOR))
        else:
            floor_objects.append(obj.name)
    floor_objects.reverse()
    return floor_objects, under


