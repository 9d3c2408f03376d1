"""Chain -> DH table: exact DH parameters between consecutive joint axes, and each link's
inertia moved into its DH frame.

A DH row has 4 parameters and a general placement of one joint frame in the previous one needs
6, so the URDF/MJCF frames themselves are not DH frames in general. The joint AXES are what the
dynamics depend on, and between two lines in space a DH row always exists: frame i has z_i on
joint i's axis and x_i along the common normal to axis i+1 (Craig's modified convention,
Introduction to Robotics, sec. 3.4), so that

    ^{i-1}T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)

holds exactly. The difference between a source link frame and DH frame i is a constant rigid
transform (both are fixed in link i), which moves the link's COM and tensor into frame i
(rotation and parallel-axis theorem) and is otherwise not needed: the tool frame plays no part
in M, V, G and tau. The choices DH leaves free are made so that the table has zeros where it
can and the frames stay close to the source's:

- x_i's sign (along +-the common normal) makes |theta_i| < pi/2 at q = 0 (no offset where the
  geometry has none), or where theta_i = +-pi/2 either way follows the source frame of link i,
  otherwise a_i >= 0;
- for parallel axes the common normal may slide along them: it starts where the previous one
  ends (d_i = 0); for coincident axes, and for the last joint, x_i = x_{i-1} (theta_i = 0);
- frame 0 lies on joint 1's axis (alpha_0 = a_0 = 0), at the point nearest the base origin, with
  x_0 the base frame's x made perpendicular to it; gravity is expressed in frame 0, so for the
  usual joint 1 along the base z, g stays (0, 0, -g);
- a prismatic joint has a direction but no line: its axis is taken through the source joint
  frame's origin.

Joint i's zero offset is what remains: theta_i (revolute) or d_i (prismatic) at q = 0. The
standard (Spong) table follows from the same frames: standard frame i = Craig frame i moved
along the common normal to axis i+1, Tx(a_i) Rx(alpha_i) (frame n: Craig frame n).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gen.importer.chain import Chain, ChainJoint
from gen.importer.tree import homogeneous, joint_element

PARALLEL = 1e-14  # |z_i x z_{i+1}| at most this: parallel axes (the round-off of unit vectors)
ALIGNED = 1e-9  # |x . x_source| at most this: the source frame gives no preference of sign
FARTHEST = 1e3  # a common normal this many robot sizes away: axes too close to parallel for DH


@dataclass(frozen=True)
class DhRow:
    """Row i: the joint, its DH parameters at q = 0 (theta and d include the zero offset), and
    DH frame i (4x4) in the base frame at q = 0."""

    joint: ChainJoint
    a: float
    alpha: float
    d: float
    theta: float
    frame: np.ndarray


@dataclass(frozen=True)
class DhTable:
    """The rows and DH frame 0 (4x4, in the base frame); `gravity` in frame 0."""

    convention: str
    base_frame: np.ndarray
    gravity: np.ndarray
    rows: tuple[DhRow, ...]

    def inertia(self, i: int) -> tuple[float, np.ndarray, np.ndarray]:
        """Link i's mass, COM and tensor about the COM, in DH frame i."""
        body, frame = self.rows[i].joint.body, self.rows[i].frame
        rotation, origin = frame[:3, :3], frame[:3, 3]
        tensor = rotation.T @ body.tensor @ rotation
        return body.mass, rotation.T @ (body.com - origin), (tensor + tensor.T) / 2


@dataclass(frozen=True)
class _Frame:
    origin: np.ndarray
    x: np.ndarray
    z: np.ndarray

    def matrix(self) -> np.ndarray:
        return homogeneous(np.column_stack([self.x, np.cross(self.z, self.x), self.z]), self.origin)


def dh_table(chain: Chain, convention: str = "modified") -> DhTable:
    """The DH table of `chain` in `convention` ("modified" or "standard"), module docstring."""
    frames, lengths = _craig_frames(chain)
    rows = []
    for i, joint in enumerate(chain.joints, start=1):
        previous, frame = frames[i - 1], frames[i]
        landing = previous.origin + lengths[i - 1] * previous.x
        rows.append(DhRow(joint, lengths[i - 1], _angle(previous.z, frame.z, previous.x), float((frame.origin - landing) @ frame.z),
                          _angle(previous.x, frame.x, frame.z), frame.matrix()))
    base = frames[0].matrix()
    if convention == "standard":
        rows, base = _standard(rows, base)
    return DhTable(convention, base, base[:3, :3].T @ chain.gravity, tuple(rows))


def _craig_frames(chain: Chain) -> tuple[list[_Frame], list[float]]:
    """Craig frames 0..n (frame 0 on joint 1's axis) and a_0 .. a_{n-1}."""
    first = chain.joints[0]
    point, axis = first.frame[:3, 3], first.axis
    landing = point - (point @ axis) * axis  # the point of joint 1's axis nearest the base origin
    lines = [(landing, axis, np.array([1.0, 0.0, 0.0]))]
    lines += [(joint.frame[:3, 3], joint.axis, joint.frame[:3, 0]) for joint in chain.joints]
    size = max([1e-3] + [float(np.linalg.norm(point)) for point, _, _ in lines])
    names = ["frame 0"] + [joint_element(joint.joint.name) for joint in chain.joints]
    frames: list[_Frame] = []
    lengths: list[float] = []
    for i, (_, z, x_source) in enumerate(lines):
        if i + 1 == len(lines):
            frames.append(_Frame(landing, frames[-1].x, z))
            break
        point, direction = lines[i + 1][0], lines[i + 1][1]
        preferred = [frames[-1].x, x_source] if frames else [x_source]
        normal = np.cross(z, direction)
        sine = float(np.linalg.norm(normal))
        if sine > PARALLEL:
            offset = point - landing
            along = float(np.cross(offset, direction) @ normal) / sine ** 2
            across = float(np.cross(offset, z) @ normal) / sine ** 2
            if max(abs(along), abs(across)) > FARTHEST * size:
                raise chain.tree.error(
                    names[i + 1], f"its axis is {math.asin(min(sine, 1.0)):.3g} rad from parallel to that of "
                                  f"{names[i]}: their common normal lies {max(abs(along), abs(across)):.3g} m away, "
                                  "where a DH table loses its digits (if the file rounds a right angle, "
                                  "--exact-right-angles reads it exactly)")
            origin = landing + along * z
            foot = point + across * direction
            x = _signed(normal / sine, preferred, foot - origin)
        else:
            origin = landing
            offset = point - origin
            across = offset - (offset @ z) * z
            if np.linalg.norm(across) > PARALLEL * size:
                foot = origin + across
                x = _signed(across / np.linalg.norm(across), preferred, across)
            else:  # the same line
                foot = origin
                x = frames[-1].x if frames else _perpendicular(x_source, z)
        frames.append(_Frame(origin, x, z))
        lengths.append(float((foot - origin) @ x))
        landing = foot
    return frames, lengths


def _signed(direction: np.ndarray, preferred: list[np.ndarray], towards: np.ndarray) -> np.ndarray:
    """+-direction: the sign that agrees with the first of `preferred` it is not perpendicular
    to, else the one pointing `towards` (a >= 0)."""
    for reference in preferred:
        agreement = float(direction @ reference)
        if abs(agreement) > ALIGNED:
            return direction if agreement > 0 else -direction
    return direction if float(direction @ towards) >= 0 else -direction


def _perpendicular(x_source: np.ndarray, z: np.ndarray) -> np.ndarray:
    """x_source made perpendicular to z (or any perpendicular if it is along z)."""
    for candidate in (x_source, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        projected = candidate - (candidate @ z) * z
        if np.linalg.norm(projected) > 1e-6:
            return projected / np.linalg.norm(projected)
    raise AssertionError("unreachable: two of the unit axes are not parallel to z")


def _angle(start: np.ndarray, end: np.ndarray, axis: np.ndarray) -> float:
    """The angle from `start` to `end` about `axis` (all unit, start and end perpendicular to it)."""
    return math.atan2(float(np.cross(start, end) @ axis), float(start @ end))


def _standard(rows: list[DhRow], base: np.ndarray) -> tuple[list[DhRow], np.ndarray]:
    """Spong's table from Craig's: frame i -> frame i Tx(a_i) Rx(alpha_i), where (a_i, alpha_i)
    are Craig's row i+1 values (0 for the last row); row i = (theta_i, d_i, a_i, alpha_i)."""
    def moved(frame: np.ndarray, a: float, alpha: float) -> np.ndarray:
        c, s = math.cos(alpha), math.sin(alpha)
        return frame @ homogeneous(np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]), np.array([a, 0.0, 0.0]))

    standard_base = moved(base, rows[0].a, rows[0].alpha)
    result = []
    for i, row in enumerate(rows):
        a, alpha = (rows[i + 1].a, rows[i + 1].alpha) if i + 1 < len(rows) else (0.0, 0.0)
        result.append(DhRow(row.joint, a, alpha, row.d, row.theta, moved(row.frame, a, alpha)))
    return result, standard_base
