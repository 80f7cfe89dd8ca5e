"""A planar biped as a description: links, joints, feet, the stance/swing symmetry, coordinates.

A robot file (``robots/<name>.json``, schema ``hzd_mj/schemas/robot.schema.json``) describes a
planar tree of rigid links joined by revolute joints, with point feet. Everything the testbed
derives for a robot (the exact analytic model, ``model.planar``; the MJCF) follows from it.

Conventions (the seed's, section 1.1, for every robot):

* The plane is (x forward, y up). Every link has an axis from its proximal point (where it
  joins its parent; the root link's is the tree's base) to its tip, and an absolute angle
  ``theta``: the axis points along ``(sin theta, -cos theta)``, so ``theta = 0`` hangs straight
  down, anticlockwise is positive, and a link pointing up (a torso) is upright at ``theta = pi``.
* A link's centre of mass lies on its axis, ``com`` [m] from its proximal point; ``inertia``
  [kg m^2] is about the centre of mass. A link joins its parent at ``attach`` [m] along the
  parent's axis, through a revolute joint whose angle is ``theta_link - theta_parent``; an
  actuated joint's motor acts on that angle, with ``armature`` [kg m^2] the reflected rotor
  inertia ``N^2 J_rotor`` added to it (the usual approximation: the rotor's kinetic energy is
  taken as ``1/2 armature (d(theta_link - theta_parent)/dt)^2``, its gyroscopic coupling with the
  link ignored).
* Extra point masses (``points``) may sit on a link's axis (the seed's hip mass ``Mh``).
* A foot is a point on a link's axis (``at`` [m] from its proximal point), walked on as a sphere
  of ``radius`` [m] whose lowest point is the foot point when the link is vertical.
* ``symmetry`` pairs the links that swap roles at a footstrike (leg a <-> leg b). The
  description is written in the labelling in which the ``stance`` foot's side is in stance.
* ``phase``: the gait's phase variable, a linear combination of the coordinates (default: the
  unactuated coordinate); the virtual constraints make every other coordinate a function of it.
* ``coordinates``: the pinned model's generalized coordinates, each ``sum_k c_k theta_k +
  offset`` over link angles (the seed's q1 = theta of the stance leg, q2 = theta_swing -
  theta_stance, q3 = theta_torso - theta_stance). There are as many as links, and they must
  determine every link angle (an invertible map); the impact's relabelling follows from them
  and the symmetry.

A robot must be planar, with point feet and one degree of underactuation in single support
(one unactuated coordinate: as many actuated joints as links minus one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SpecError
from ..jsonfile import NAME_PATTERN, Section, kind_of, number, read_json_file

__all__ = ["Coordinate", "Foot", "Joint", "Link", "PointMass", "ROBOTS_DIR", "Robot", "TOP_KEYS", "find_robot", "load_robot",
           "parse_robot"]

ROBOTS_DIR = Path(__file__).resolve().parents[2] / "robots"
"""The shipped robot files (``robots/biped3.json``, ``robots/rabbit.json``)."""

TOP_KEYS = ("$schema", "name", "description", "gravity", "links", "feet", "stance", "symmetry", "coordinates", "phase")
LINK_KEYS = ("name", "parent", "attach", "length", "mass", "com", "inertia", "points", "joint")
JOINT_KEYS = ("name", "actuated", "armature", "torque_limit", "range")
POINT_KEYS = ("name", "at", "mass")
FOOT_KEYS = ("name", "link", "at", "radius")
COORDINATE_KEYS = ("name", "angle", "offset")
MAX_LINKS = 32
"""More links than any planar walker needs; a bound on what one file may ask."""
INVERTIBLE_COND = 1e8
"""The coordinates' map to the link angles must be this well conditioned (it is a small integer matrix)."""


@dataclass(frozen=True)
class PointMass:
    """A point mass on a link's axis."""

    name: str
    at: float
    """Distance from the link's proximal point along its axis [m]."""
    mass: float
    """[kg]"""


@dataclass(frozen=True)
class Joint:
    """The revolute joint between a link and its parent (angle: theta_link - theta_parent)."""

    name: str
    actuated: bool
    armature: float = 0.0
    """Reflected rotor inertia N^2 J_rotor on the joint angle [kg m^2]."""
    torque_limit: float | None = None
    """Peak motor torque [N m] (None: unlimited)."""
    range: tuple[float, float] | None = None
    """The joint angle's allowed range [rad] (None: any angle)."""


@dataclass(frozen=True)
class Link:
    """A rigid link of the tree."""

    name: str
    parent: str | None
    """The parent link (None for the root)."""
    attach: float
    """Where it joins its parent, along the parent's axis from the parent's proximal point [m]."""
    length: float
    """From its proximal point to its tip [m] (drawn; a foot or a child may sit anywhere on the axis)."""
    mass: float
    """[kg] (the link's own; ``points`` add to it)."""
    com: float
    """Its centre of mass along its axis from its proximal point [m]."""
    inertia: float
    """About its centre of mass, normal to the plane [kg m^2]."""
    points: tuple[PointMass, ...] = ()
    joint: Joint | None = None
    """The joint to its parent (None for the root)."""


@dataclass(frozen=True)
class Foot:
    """A point foot on a link's axis, walked on as a sphere."""

    name: str
    link: str
    at: float
    """[m] from the link's proximal point along its axis."""
    radius: float
    """The sphere's radius [m] (the engines' collision geometry; the analytic model's foot is the point)."""


@dataclass(frozen=True)
class Coordinate:
    """A generalized coordinate: ``sum_k angle[k] * theta_k + offset`` [rad]."""

    name: str
    angle: tuple[tuple[str, float], ...]
    offset: float = 0.0


@dataclass(frozen=True)
class Robot:
    """A planar biped (see the module docstring for the conventions)."""

    name: str
    description: str
    gravity: float
    """[m/s^2]"""
    links: tuple[Link, ...]
    feet: tuple[Foot, Foot]
    stance: str
    """The stance foot of the description's labelling."""
    symmetry: tuple[tuple[str, str], ...]
    coordinates: tuple[Coordinate, ...]
    phase: tuple[tuple[str, float], ...] = ()
    """The gait's phase variable ``theta = sum_i c_i q_i`` over coordinate names, monotonic along
    a step (RABBIT: q1 + q3/2 + q5, the stance leg's mean angle); () for the unactuated
    coordinate itself (the seed's q1)."""

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(k.name for k in self.links)

    def link(self, name: str) -> Link:
        return self.links[self.link_names.index(name)]

    @property
    def joints(self) -> tuple[Joint, ...]:
        """Every joint, in link order (the root has none)."""
        return tuple(k.joint for k in self.links if k.joint is not None)

    @property
    def actuated(self) -> tuple[Joint, ...]:
        """The actuated joints, in link order (the order of the motor torques)."""
        return tuple(j for j in self.joints if j.actuated)

    @property
    def total_mass(self) -> float:
        """[kg]"""
        return sum(k.mass + sum(p.mass for p in k.points) for k in self.links)

    @property
    def stance_foot(self) -> Foot:
        return self.feet[0] if self.feet[0].name == self.stance else self.feet[1]

    @property
    def swing_foot(self) -> Foot:
        return self.feet[1] if self.feet[0].name == self.stance else self.feet[0]

    def swapped(self, name: str) -> str:
        """The link that takes ``name``'s role after a footstrike (itself when unpaired)."""
        for a, b in self.symmetry:
            if name == a:
                return b
            if name == b:
                return a
        return name

    def angle_matrix(self) -> tuple[np.ndarray, np.ndarray]:
        """``(C, o)`` with ``q = C theta + o``: C (n, n) over the links in order, o (n,) [rad]."""
        n = len(self.links)
        c = np.zeros((n, n))
        for i, coord in enumerate(self.coordinates):
            for link, coef in coord.angle:
                c[i, self.link_names.index(link)] += coef
        return c, np.array([coord.offset for coord in self.coordinates])

    def as_dict(self) -> dict:
        """The robot file's content (what ``parse_robot`` reads back to an equal Robot)."""

        def link(k: Link) -> dict:
            out: dict[str, Any] = {"name": k.name, "parent": k.parent}
            if k.parent is not None:
                out["attach"] = k.attach
            out.update(length=k.length, mass=k.mass, com=k.com, inertia=k.inertia)
            if k.points:
                out["points"] = [{"name": p.name, "at": p.at, "mass": p.mass} for p in k.points]
            if k.joint is not None:
                j = k.joint
                out["joint"] = {"name": j.name, "actuated": j.actuated, "armature": j.armature,
                                **({"torque_limit": j.torque_limit} if j.torque_limit is not None else {}),
                                **({"range": list(j.range)} if j.range is not None else {})}
            return out

        return {
            "name": self.name, "description": self.description, "gravity": self.gravity,
            "links": [link(k) for k in self.links],
            "feet": [{"name": f.name, "link": f.link, "at": f.at, "radius": f.radius} for f in self.feet],
            "stance": self.stance, "symmetry": [list(p) for p in self.symmetry],
            "coordinates": [{"name": c.name, "angle": dict(c.angle), **({"offset": c.offset} if c.offset else {})}
                            for c in self.coordinates],
            **({"phase": dict(self.phase)} if self.phase else {}),
        }


def _name(value: Any, path: str) -> str:
    if not isinstance(value, str) or not NAME_PATTERN.fullmatch(value):
        raise SpecError(f"{path}: a name of letters, digits, '_' and '-' (1 to 64 characters), got {kind_of(value)}")
    return value


def _list(value: Any, path: str, what: str) -> list:
    if not isinstance(value, list) or not value:
        raise SpecError(f"{path}: expected a non-empty list of {what}, got {kind_of(value)}")
    return value


def _nonneg(sec: Section, key: str, default: float | None = None) -> float:
    v = sec.number(key, default)
    if v is None:
        raise SpecError(f"{sec.path}.{key}: required (a number)")
    if v < 0:
        raise SpecError(f"{sec.path}.{key}: must be a non-negative number, got {v:g}")
    return v


def _joint(value: Any, path: str) -> Joint:
    sec = Section(value, path, JOINT_KEYS)
    actuated = sec.require("actuated", "true or false: whether a motor drives the joint")
    if not isinstance(actuated, bool):
        raise SpecError(f"{path}.actuated: expected true or false, got {kind_of(actuated)}")
    limit = sec.number("torque_limit", None, positive=True)
    rng = None
    if sec.has("range"):
        lo, hi = sec.numbers("range", length=2)
        if not lo < hi:
            raise SpecError(f"{path}.range: [lower, upper] with lower < upper [rad], got [{lo:g}, {hi:g}]")
        rng = (lo, hi)
    if not actuated and (limit is not None or sec.number("armature", 0.0) != 0.0):
        raise SpecError(f"{path}: an unactuated joint has no torque_limit or armature (no motor)")
    return Joint(_name(sec.require("name", "the joint's name, e.g. hip_a"), f"{path}.name"), actuated, _nonneg(sec, "armature", 0.0),
                 limit, rng)


def _point(value: Any, path: str) -> PointMass:
    sec = Section(value, path, POINT_KEYS)
    name = _name(sec.require("name", "the point's name, e.g. hip"), f"{path}.name")
    return PointMass(name, number(sec.require("at", "its distance along the link [m]"), f"{path}.at"), _nonneg(sec, "mass"))


def _link(value: Any, path: str) -> Link:
    sec = Section(value, path, LINK_KEYS)
    name = _name(sec.require("name", "the link's name, e.g. torso"), f"{path}.name")
    parent = sec.require("parent", "the parent link's name, or null for the root")
    if parent is not None:
        parent = _name(parent, f"{path}.parent")
    raw_points = value.get("points", [])
    if not isinstance(raw_points, list):
        raise SpecError(f"{path}.points: expected a list of point masses [{{name, at, mass}}, ...], got {kind_of(raw_points)}")
    points = tuple(_point(p, f"{path}.points[{i}]") for i, p in enumerate(raw_points))
    joint = None
    if parent is None:
        if sec.has("joint") or sec.has("attach"):
            raise SpecError(f"{path}: the root link has no joint and no attach (it is the tree's base)")
    else:
        joint = _joint(sec.require("joint", "the joint to its parent: {name, actuated, ...}"), f"{path}.joint")
    length = sec.number("length", None, positive=True)
    if length is None:
        raise SpecError(f"{path}.length: required (a positive number [m])")
    mass = _nonneg(sec, "mass")
    com = sec.number("com", None)
    if com is None:
        raise SpecError(f"{path}.com: required (the centre of mass's distance along the link [m])")
    attach = sec.number("attach", 0.0) if parent is not None else 0.0
    return Link(name, parent, attach, length, mass, com, _nonneg(sec, "inertia"), points, joint)


def _foot(value: Any, path: str, links: dict[str, Link]) -> Foot:
    sec = Section(value, path, FOOT_KEYS)
    name = _name(sec.require("name", "the foot's name, e.g. foot_a"), f"{path}.name")
    link = _name(sec.require("link", "the link it ends"), f"{path}.link")
    if link not in links:
        raise SpecError(f"{path}.link: no link {link!r}; links: {', '.join(links)}")
    at = sec.number("at", links[link].length)
    assert at is not None
    radius = sec.number("radius", None, positive=True)
    if radius is None:
        raise SpecError(f"{path}.radius: required (the sphere foot's radius [m])")
    return Foot(name, link, at, radius)


def _coordinate(value: Any, path: str, links: dict[str, Link]) -> Coordinate:
    sec = Section(value, path, COORDINATE_KEYS)
    name = _name(sec.require("name", "the coordinate's name, e.g. q1"), f"{path}.name")
    angle = Section(sec.require("angle", "{link: coefficient, ...}: the link angles it sums"), f"{path}.angle", tuple(links))
    terms = tuple((k, number(v, f"{path}.angle.{k}", nonzero=True)) for k, v in angle.value.items())
    if not terms:
        raise SpecError(f"{path}.angle: give at least one link's coefficient")
    return Coordinate(name, terms, sec.number("offset", 0.0) or 0.0)


def parse_robot(raw: Any, where: str = "robot") -> Robot:
    """A robot file's content, validated; every failure one line ``SpecError`` naming the field.

    Args:
      raw: the decoded JSON.
      where: the name its messages start with (the file, or ``robot`` inside a gait file).
    """
    try:
        return _parse(Section(raw, "", TOP_KEYS))
    except SpecError as err:
        raise SpecError(f"{where}: {err}") from None


def _parse(sec: Section) -> Robot:
    name = _name(sec.require("name", "the robot's name, e.g. rabbit"), "name")
    desc = sec.value.get("description", "")
    if not isinstance(desc, str):
        raise SpecError(f"description: expected a string, got {kind_of(desc)}")
    gravity = sec.number("gravity", 9.81, positive=True)
    raw_links = _list(sec.require("links", "the list of links, the root first"), "links", "links")
    if len(raw_links) > MAX_LINKS:
        raise SpecError(f"links: {len(raw_links)} links; a robot has at most {MAX_LINKS}")
    links: dict[str, Link] = {}
    for i, v in enumerate(raw_links):
        k = _link(v, f"links[{i}]")
        if k.name in links:
            raise SpecError(f"links[{i}].name: {k.name!r} is given twice")
        if i == 0 and k.parent is not None:
            raise SpecError("links[0].parent: the first link is the root: its parent is null")
        if i > 0 and k.parent is None:
            raise SpecError(f"links[{i}].parent: only the first link is the root; name its parent (one of {', '.join(links)})")
        if k.parent is not None and k.parent not in links:
            raise SpecError(f"links[{i}].parent: no link {k.parent!r} before it; list a parent before its children")
        links[k.name] = k
    joint_names = [k.joint.name for k in links.values() if k.joint is not None]
    if len(set(joint_names)) != len(joint_names):
        raise SpecError("links: two joints share a name; name each joint once")
    raw_feet = _list(sec.require("feet", "the two feet: [{name, link, radius}, ...]"), "feet", "feet")
    if len(raw_feet) != 2:
        raise SpecError(f"feet: a biped has two feet, got {len(raw_feet)}")
    feet = (_foot(raw_feet[0], "feet[0]", links), _foot(raw_feet[1], "feet[1]", links))
    if feet[0].name == feet[1].name:
        raise SpecError("feet[1].name: the two feet need two names")
    stance = _name(sec.require("stance", "the foot in stance in this labelling"), "stance")
    if stance not in (feet[0].name, feet[1].name):
        raise SpecError(f"stance: one of the feet, {feet[0].name} or {feet[1].name}; got {stance!r}")
    pairs: list[tuple[str, str]] = []
    for i, p in enumerate(_list(sec.require("symmetry", "the link pairs that swap at a footstrike"), "symmetry", "link pairs")):
        if not (isinstance(p, list) and len(p) == 2 and all(isinstance(x, str) and x in links for x in p) and p[0] != p[1]):
            raise SpecError(f"symmetry[{i}]: a pair of two different link names, e.g. [\"leg_a\", \"leg_b\"]")
        pairs.append((p[0], p[1]))
    paired = [x for p in pairs for x in p]
    if len(set(paired)) != len(paired):
        raise SpecError("symmetry: a link is in two pairs")
    coords = tuple(_coordinate(v, f"coordinates[{i}]", links)
                   for i, v in enumerate(_list(sec.require("coordinates", "the generalized coordinates"), "coordinates", "coordinates")))
    phase: tuple[tuple[str, float], ...] = ()
    if sec.has("phase"):
        ph = Section(sec.value["phase"], "phase", tuple(c.name for c in coords))
        phase = tuple((k, number(v, f"phase.{k}", nonzero=True)) for k, v in ph.value.items())
        if not phase:
            raise SpecError("phase: give at least one coordinate's coefficient, e.g. {\"q1\": 1}")
    robot = Robot(name, desc, gravity, tuple(links.values()), feet, stance, tuple(pairs), coords, phase)
    _check_whole(robot)
    return robot


def _check_whole(robot: Robot) -> None:
    """The rules between fields: symmetry, coordinates, underactuation, feet on swapped links."""
    n = len(robot.links)
    if len(robot.coordinates) != n:
        raise SpecError(f"coordinates: {len(robot.coordinates)} given; a planar tree of {n} links pinned at its stance foot has {n}")
    if len({c.name for c in robot.coordinates}) != n:
        raise SpecError("coordinates: two coordinates share a name")
    c, _ = robot.angle_matrix()
    if np.linalg.cond(c) > INVERTIBLE_COND:
        raise SpecError("coordinates: they do not determine every link angle (their matrix over the links is singular)")
    if len(robot.actuated) != n - 1:
        raise SpecError(f"links: {len(robot.actuated)} actuated joints; one degree of underactuation needs {n - 1} "
                        f"(every joint actuated, the stance foot a passive pivot)")
    a, b = robot.feet
    if robot.swapped(a.link) != b.link or a.at != b.at or a.radius != b.radius:
        raise SpecError("feet: the two feet must sit at the same place on links that swap (symmetry) and have one radius")
    for x, y in robot.symmetry:
        kx, ky = robot.link(x), robot.link(y)
        if robot.swapped(kx.parent or "") != (ky.parent or "") or (kx.attach, kx.length, kx.mass, kx.com, kx.inertia) != \
                (ky.attach, ky.length, ky.mass, ky.com, ky.inertia) or kx.points != ky.points:
            raise SpecError(f"symmetry: {x} and {y} swap roles, so they must be alike (parent, attach, length, mass, com, inertia, points)")
        jx, jy = kx.joint, ky.joint
        if jx is not None and jy is not None and (jx.actuated, jx.armature, jx.torque_limit, jx.range) != \
                (jy.actuated, jy.armature, jy.torque_limit, jy.range):
            raise SpecError(f"symmetry: the joints of {x} and {y} must be alike (actuated, armature, torque_limit, range)")
    if not all(math.isfinite(k.com) for k in robot.links):
        raise SpecError("links: a centre of mass is not finite")


def find_robot(name_or_path: str, base: Path | None = None) -> Path:
    """The file of a robot named in a gait file: a shipped robot's name (``rabbit``:
    ``robots/rabbit.json``) or a path (relative to ``base``, the gait file's folder)."""
    if NAME_PATTERN.fullmatch(name_or_path) and not name_or_path.endswith(".json"):
        path = ROBOTS_DIR / f"{name_or_path}.json"
        if not path.is_file():
            shipped = ", ".join(sorted(p.stem for p in ROBOTS_DIR.glob("*.json")))
            raise SpecError(f"robot: no shipped robot {name_or_path!r} (shipped: {shipped}); or give a path to a robot file")
        return path
    path = Path(name_or_path)
    return path if path.is_absolute() or base is None else base / path


def load_robot(name_or_path: str | Path, base: Path | None = None) -> Robot:
    """A robot by its shipped name or its file's path (SpecError naming the file and the field)."""
    path = find_robot(str(name_or_path), base)
    _, raw = read_json_file(path, "robot file", "robots/rabbit.json")
    return parse_robot(raw, str(path))


def biped3(params: Any = None, foot_radius: float = 0.002) -> Robot:
    """The seed's three-link biped as a description, from its ``BipedParams`` (default: the
    seed's): the torso is the root (its proximal point the hip, with the hip mass ``Mh`` a point
    there and ``Mt`` at ``l``), each leg a massless rod with ``m`` at its middle, the foot at its
    end; the seed's coordinates (q1 stance leg, q2 swing relative to it, q3 torso relative to
    it). ``robots/biped3.json`` is ``biped3()`` (tests/test_robot.py)."""
    from .params import BipedParams

    p = params if params is not None else BipedParams()
    hip = Joint("hip_a", True)
    legs = tuple(Link(f"leg_{s}", "torso", 0.0, p.r, p.m, 0.5 * p.r, 0.0, (), Joint(f"hip_{s}", True)) for s in "ab")
    assert legs[0].joint == hip
    torso = Link("torso", None, 0.0, p.l, p.Mt, p.l, 0.0, (PointMass("hip", 0.0, p.Mh),))
    feet = (Foot("foot_a", "leg_a", p.r, foot_radius), Foot("foot_b", "leg_b", p.r, foot_radius))
    coords = (Coordinate("q1", (("leg_a", 1.0),)), Coordinate("q2", (("leg_b", 1.0), ("leg_a", -1.0))),
              Coordinate("q3", (("torso", 1.0), ("leg_a", -1.0))))
    return Robot("biped3", "The seed's planar three-link biped with torso: point masses m at mid-leg, Mh at the hip, Mt at l "
                 "above it (seed section 1.1); the seed's coordinates.", p.g, (torso, *legs), feet, "foot_a", (("leg_a", "leg_b"),),
                 coords)
