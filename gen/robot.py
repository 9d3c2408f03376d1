"""Robot definition: the TOML robot file (DH table + link inertias) and its validation.

This is the first stage of the pipeline (definition -> geometry -> kinematics -> dynamics ->
code). Everything downstream consumes a validated :class:`Robot`. The validator accepts what is
mathematically valid, warns about what is physically odd and refuses only what is wrong:

- a bad file raises :class:`RobotFileError`, whose one-line message names the file, the field
  and the reason;
- a valid file whose data are physically odd (an idealised link: zero mass with inertia, a
  tensor that violates the triangle inequality; or a probable unit mistake: a link longer than
  100 m, ...) loads, and `Robot.warnings` lists one :class:`RobotFileWarning` per finding;
  `load(..., strict=True)` raises the first of them as a RobotFileError instead.

Warnings are data on the Robot rather than Python `warnings`: they belong to the file they
describe, need no global filter state (which would drop repeats, or turn every library's
DeprecationWarning into an error under `-W error`), and a caller can print, test or refuse them.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sympy as sp

from gen.files import MEBIBYTE, UnreadableFile, one_line, read_bytes

ROBOTS_DIR = Path(__file__).parent / "robots"
NAME_PATTERN = re.compile(r"[a-z](?:_?[a-z0-9])*\Z")
"""A robot's name: lower-case letters, digits and single underscores, starting with a letter and
not ending with an underscore. It prefixes C identifiers and CasADi function names
(NAME_mass_matrix), and CasADi refuses a function name with a double underscore."""
NAME_RULE = "[a-z][a-z0-9_]* without '__' or a trailing '_'"
MAX_FILE_BYTES = MEBIBYTE  # a 7-link robot file is 5 KiB
CONVENTIONS = ("standard", "modified")
JOINT_TYPES = ("revolute", "prismatic")
TOOL_FIELDS = ("xyz", "rpy")
"""The optional [tool] table: the tool frame's origin [m] and roll, pitch, yaw [rad] in the last
link frame (URDF's <origin xyz rpy> convention: R = Rz(yaw) Ry(pitch) Rx(roll))."""
ANGLE_PATTERN = re.compile(r"\s*([+-]?)\s*(?:(\d+)\s*\*\s*)?pi\s*(?:/\s*(\d+))?\s*\Z")
BARE_KEY = re.compile(r"[A-Za-z0-9_-]+\Z")  # a key echoed without quotes
ANGLE_DIGITS = 9  # k and n of "k*pi/n" have at most this many digits
PARAMETERS_PER_LINK = 10
STANDARD_PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
"""The 10 standard parameters of a link, in Link.standard_parameters() (Pinocchio's) order."""
DRIVE_FIELDS = ("rotor_inertia", "viscous", "coulomb")
"""The optional drive data of a link: reflected rotor inertia [kg m^2 or kg], viscous friction
[N m s/rad or N s/m] and Coulomb friction [N m or N] (gen.drives)."""
# The longest identifier derived from the name, NAME_params_inverse_dynamics, then has 63
# characters: C99's minimum for significant initial characters of an internal identifier or
# macro name (C99 5.2.4.1); every generated file name stays far below 255 bytes.
NAME_MAX_LENGTH = 39
# Every number of the file has at most this magnitude. The model's constants are products of
# at most three of them (m a^2, m g c, ...), so none can overflow a double (1.8e308).
MAX_MAGNITUDE = 1e50
# Relative to the largest principal moment: a moment down to -tolerance counts as zero (a
# semi-definite tensor printed with 7 significant digits), and the triangle inequality may be
# exceeded by as much before a warning.
INERTIA_TOLERANCE = 1e-6
SHOWN_CHARACTERS = 40  # an echoed value (a name, an angle string, a key) is cut to this length

# Sanity limits: valid values beyond these are almost certainly unit mistakes (warnings).
LONGEST_LINK = 100.0  # m, for |a|, |d| and |com|
HEAVIEST_LINK = 1e4  # kg
EARTH_GRAVITY = (9.7, 9.9)  # m/s^2; zero (no gravity) is accepted as deliberate
GYRATION_FACTOR = 10.0  # radius of gyration sqrt(I_max / m) at most this times the robot's size


class RobotFileError(ValueError):
    """A robot file that cannot be used; the message is one line: `file: field: reason`."""

    def __init__(self, path: Path | str, field_name: str, reason: str):
        self.path, self.field, self.reason = str(path), field_name, reason
        super().__init__(one_line(f"{path}: {field_name}: {reason}"))


@dataclass(frozen=True)
class RobotFileWarning:
    """A valid value that is physically odd (an idealisation or a probable unit mistake);
    `str()` is one line, `file: field: reason`."""

    path: str
    field: str
    reason: str

    def __str__(self) -> str:
        return one_line(f"{self.path}: {self.field}: {self.reason}")

    def error(self) -> RobotFileError:
        """The same finding as an error (for strict validation)."""
        return RobotFileError(self.path, self.field, self.reason)


def raise_if_strict(warnings: tuple[RobotFileWarning, ...], strict: bool) -> None:
    """Strict validation: the first warning, if any, becomes a RobotFileError."""
    if strict and warnings:
        raise warnings[0].error()


def _shown(value: str) -> str:
    """A string value as echoed in a message: quoted, cut to SHOWN_CHARACTERS."""
    return repr(value) if len(value) <= SHOWN_CHARACTERS else repr(value[:SHOWN_CHARACTERS]) + "..."


@dataclass(frozen=True)
class Link:
    """One row of the DH table plus the link's inertial data (frame-i axes, about the COM).

    `load` always gives numbers. A Link built directly (bypassing validation) may hold SymPy
    symbols for a, d, mass, com and inertia, for closed-form derivations on the SymPy back-end."""

    joint: str
    a: float
    alpha: sp.Expr
    d: float
    theta: sp.Expr
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]  # Ixx, Iyy, Izz, Ixy, Ixz, Iyz
    transmission: float | None = None
    limits: tuple[float, float] | None = None
    effort: float | None = None
    velocity: float | None = None
    rotor_inertia: float | None = None
    viscous: float | None = None
    coulomb: float | None = None

    @property
    def revolute(self) -> bool:
        """True for a revolute joint (q adds to theta), False for a prismatic one (q adds to d)."""
        return self.joint == "revolute"

    def inertia_tensor(self) -> tuple[tuple[float, ...], ...]:
        """The 3x3 inertia tensor about the COM (frame-i axes)."""
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia
        return ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))

    def standard_parameters(self) -> tuple[float, ...]:
        """The 10 standard parameters, Pinocchio's order and reference point:
        [m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz], inertia about the frame-i origin
        (parallel-axis theorem: I_O = I_C + m (|c|^2 1 - c c^T))."""
        m, (cx, cy, cz) = self.mass, self.com
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia
        return (
            m, m * cx, m * cy, m * cz,
            ixx + m * (cy * cy + cz * cz),
            ixy - m * cx * cy,
            iyy + m * (cx * cx + cz * cz),
            ixz - m * cx * cz,
            iyz - m * cy * cz,
            izz + m * (cx * cx + cy * cy),
        )


@dataclass(frozen=True)
class Tool:
    """The tool frame: a fixed transform after the last link frame, T = Tr(xyz) Rz(yaw) Ry(pitch)
    Rx(roll) (the robot file's [tool]; the identity when it has none). Angles are exact SymPy
    numbers like the DH angles, so "pi/2" gives exact zeros and ones."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[sp.Expr, sp.Expr, sp.Expr] = (sp.Integer(0), sp.Integer(0), sp.Integer(0))

    def rotation(self) -> tuple[tuple[float, float, float], ...]:
        """The 3x3 rotation Rz(yaw) Ry(pitch) Rx(roll) as rows, from exact cosines and sines."""
        (cr, sr), (cp, sp_), (cy, sy) = ((sp.cos(angle), sp.sin(angle)) for angle in self.rpy)
        rows = ((cy * cp, cy * sp_ * sr - sy * cr, cy * sp_ * cr + sy * sr),
                (sy * cp, sy * sp_ * sr + cy * cr, sy * sp_ * cr - cy * sr),
                (-sp_, cp * sr, cp * cr))
        return tuple(tuple(float(sp.N(entry, 20)) for entry in row) for row in rows)


@dataclass(frozen=True)
class Robot:
    """A validated robot file. `gravity` is the gravitational acceleration in the base frame;
    `coulomb_width` [rad/s or m/s] the width of the smooth sign function of Coulomb friction
    (gen.drives; required when a link has `coulomb`)."""

    name: str
    convention: str
    gravity: tuple[float, float, float]
    links: tuple[Link, ...]
    source: Path = field(compare=False)
    sha256: str = field(compare=False)
    warnings: tuple[RobotFileWarning, ...] = field(default=(), compare=False)
    coulomb_width: float | None = None
    tool: Tool = field(default_factory=lambda: Tool())

    @property
    def ndof(self) -> int:
        """N, the number of joints (one per link)."""
        return len(self.links)

    def standard_parameters(self) -> list[float]:
        """The run-time parameter vector p: 10 standard parameters per link, base to tip."""
        return [value for link in self.links for value in link.standard_parameters()]


def resolve(name_or_path: str) -> Path:
    """A shipped robot by name (gen/robots/NAME.toml), otherwise a path to a robot file."""
    if NAME_PATTERN.match(name_or_path) and (ROBOTS_DIR / f"{name_or_path}.toml").is_file():
        return ROBOTS_DIR / f"{name_or_path}.toml"
    return Path(name_or_path)


def shipped_robots() -> list[str]:
    """The names of the shipped robot files (gen/robots/NAME.toml)."""
    return sorted(path.stem for path in ROBOTS_DIR.glob("*.toml"))


def load(name_or_path: str | Path, strict: bool = False) -> Robot:
    """Read and validate a robot file; raise RobotFileError naming file, field and reason.
    Physically odd values are listed in `Robot.warnings`, or raised if `strict`."""
    path = resolve(str(name_or_path))
    if not os.path.lexists(path):
        raise RobotFileError(path, "file", f"No such file or directory (give a robot file, or a shipped robot: "
                                           f"{', '.join(shipped_robots())})")
    return from_bytes(read_regular_file(path), path, strict)


def from_bytes(raw: bytes, path: Path, strict: bool = False) -> Robot:
    """Validate the robot file `raw` (bytes of TOML) as if read from `path` (which messages name
    and generated files record); as `load`."""
    try:
        text = raw.decode("utf-8").removeprefix("\ufeff")  # a byte-order mark is allowed
        data = tomllib.loads(text)
    except UnicodeDecodeError as error:
        raise RobotFileError(path, "file", f"not UTF-8 text ({error})") from None
    except RecursionError:
        raise RobotFileError(path, "file", "not valid TOML (arrays or tables nested too deeply)") from None
    except ValueError as error:  # tomllib.TOMLDecodeError, or an integer of over 4300 digits
        raise RobotFileError(path, "file", f"not valid TOML ({error})") from None
    robot = _parse(path, data, hashlib.sha256(raw).hexdigest())
    raise_if_strict(robot.warnings, strict)
    return robot


def read_regular_file(path: Path, max_bytes: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most `max_bytes` with a UTF-8 path (generated files record
    it; gen.files.read_bytes: a FIFO, device or directory is refused without waiting on it)."""
    try:
        return read_bytes(path, max_bytes)
    except UnreadableFile as error:
        raise RobotFileError(path, "file", error.reason) from None


def _parse(path: Path, data: dict, sha256: str) -> Robot:
    fields = _Fields(path)
    known = {"name", "convention", "gravity", "link", "coulomb_width", "tool"}
    fields.no_unknown(data, known, "")
    name = fields.string(data, "name")
    if len(name) > NAME_MAX_LENGTH:
        raise RobotFileError(path, "name", f"must have at most {NAME_MAX_LENGTH} characters, got {len(name)} ({_shown(name)})")
    if not NAME_PATTERN.match(name):
        raise RobotFileError(path, "name", f"{_shown(name)} is not a C identifier of the form {NAME_RULE} "
                                            "(CasADi refuses such function names)")
    convention = fields.choice(data, "convention", CONVENTIONS)
    gravity = fields.vector(data, "gravity", 3)
    _check_gravity(fields, gravity)
    rows = data.get("link")
    if not rows:
        raise RobotFileError(path, "link", "missing: at least one [[link]] table is required")
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise RobotFileError(path, "link", f"must be an array of [[link]] tables, got {type(rows).__name__}")
    links = tuple(_parse_link(fields, row, f"link[{i + 1}]") for i, row in enumerate(rows))
    coulomb_width = fields.positive(data, "coulomb_width") if "coulomb_width" in data else None
    with_coulomb = [i + 1 for i, link in enumerate(links) if link.coulomb is not None]
    if with_coulomb and coulomb_width is None:
        raise RobotFileError(path, "coulomb_width", f"missing: link[{with_coulomb[0]}].coulomb needs the width "
                                                    "[rad/s or m/s] of the smooth sign function tanh(qd / width)")
    size = _size(links)
    for i, link in enumerate(links):
        _check_link(fields, link, f"link[{i + 1}]", size)
    tool = _parse_tool(fields, data["tool"]) if "tool" in data else Tool()
    return Robot(name, convention, gravity, links, path, sha256, tuple(fields.warnings), coulomb_width, tool)


def _parse_tool(fields: _Fields, table: object) -> Tool:
    """The [tool] table: xyz [m] and rpy [rad, numbers or 'k*pi/n'], each optional (zero)."""
    if not isinstance(table, dict):
        raise RobotFileError(fields.path, "tool", f"must be a table ([tool]), got {type(table).__name__}")
    fields.no_unknown(table, set(TOOL_FIELDS), "tool")
    xyz = fields.vector(table, "xyz", 3, "tool") if "xyz" in table else Tool.xyz
    rpy = fields.angles(table, "rpy", 3, "tool") if "rpy" in table else Tool.rpy
    if math.hypot(*xyz) > LONGEST_LINK:
        fields.warn("tool.xyz", f"{math.hypot(*xyz):.6g} m from the last link frame is longer than {LONGEST_LINK:g} m "
                                "(a length in mm?)")
    return Tool(xyz, rpy)


def _parse_link(fields: _Fields, row: dict, where: str) -> Link:
    optional = {"transmission", "limits", "effort", "velocity", *DRIVE_FIELDS}
    required = {"joint", "a", "alpha", "d", "theta", "mass", "com", "inertia"}
    fields.no_unknown(row, required | optional, where)
    joint = fields.choice(row, "joint", JOINT_TYPES, where)
    mass = fields.non_negative(row, "mass", where)
    com = fields.vector(row, "com", 3, where)
    inertia = fields.vector(row, "inertia", 6, where)
    _check_semi_definite(fields.path, f"{where}.inertia", inertia)
    limits = fields.vector(row, "limits", 2, where) if "limits" in row else None
    if limits is not None and not limits[0] < limits[1]:
        raise RobotFileError(fields.path, f"{where}.limits", f"lower limit must be below upper, got {list(limits)}")
    return Link(
        joint=joint,
        a=fields.number(row, "a", where),
        alpha=fields.angle(row, "alpha", where),
        d=fields.number(row, "d", where),
        theta=fields.angle(row, "theta", where),
        mass=mass,
        com=com,
        inertia=inertia,
        transmission=fields.positive(row, "transmission", where) if "transmission" in row else None,
        limits=limits,
        effort=fields.positive(row, "effort", where) if "effort" in row else None,
        velocity=fields.positive(row, "velocity", where) if "velocity" in row else None,
        **{key: fields.non_negative(row, key, where) if key in row else None for key in DRIVE_FIELDS},
    )


def principal_moments(inertia: tuple[float, ...]) -> np.ndarray:
    """The principal moments of an inertia tensor (Ixx, Iyy, Izz, Ixy, Ixz, Iyz), ascending."""
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    return np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))


def _moments(values: np.ndarray) -> list[float]:
    return [float(f"{value:.6g}") for value in values]


def _check_semi_definite(path: Path, where: str, inertia: tuple[float, ...]) -> None:
    """An inertia tensor is positive semi-definite: point masses and slender rods have zero
    principal moments; one below -tolerance (relative to the largest) is an error."""
    principal = principal_moments(inertia)
    if principal[0] < -INERTIA_TOLERANCE * np.abs(principal).max():
        raise RobotFileError(path, where, f"not positive semi-definite (principal moments {_moments(principal)})")


def _check_gravity(fields: _Fields, gravity: tuple[float, ...]) -> None:
    magnitude = math.hypot(*gravity)
    low, high = EARTH_GRAVITY
    if magnitude != 0.0 and not low <= magnitude <= high:
        fields.warn("gravity", f"magnitude {magnitude:.6g} m/s^2 is not about 9.81 (a unit mistake?)")


def _size(links: tuple[Link, ...]) -> float:
    """A length no part of the robot exceeds: the DH lengths added up, plus the farthest COM."""
    return sum(abs(link.a) + abs(link.d) for link in links) + max(math.hypot(*link.com) for link in links)


def _check_link(fields: _Fields, link: Link, where: str, size: float) -> None:
    """Warnings, in field order: values that are almost certainly unit mistakes (millimetres,
    grams, kg mm^2), and a link that is not a physical rigid body: zero mass with a centre of
    mass or an inertia, or principal moments that violate the triangle inequality (each at most
    the sum of the other two, within the tolerance; measured tensors may violate it slightly)."""
    for key in ("a", "d"):
        if abs(getattr(link, key)) > LONGEST_LINK:
            fields.warn(f"{where}.{key}", f"{abs(getattr(link, key)):.6g} m is longer than {LONGEST_LINK:g} m "
                                          "(a length in mm?)")
    if link.mass > HEAVIEST_LINK:
        fields.warn(f"{where}.mass", f"{link.mass:.6g} kg is above {HEAVIEST_LINK / 1000:g} t (a mass in g?)")
    if link.mass == 0.0 and any(link.inertia):
        fields.warn(f"{where}.mass", "zero mass with a non-zero inertia tensor (physically inconsistent)")
    if math.hypot(*link.com) > LONGEST_LINK:
        fields.warn(f"{where}.com", f"{math.hypot(*link.com):.6g} m from the frame origin is longer than "
                                    f"{LONGEST_LINK:g} m (a length in mm?)")
    if link.mass == 0.0 and any(link.com):
        fields.warn(f"{where}.com", "zero mass with a centre of mass away from the origin: "
                                    "the first moment m*c is zero, the com has no effect")
    principal = principal_moments(link.inertia)
    if principal[2] > principal[0] + principal[1] + INERTIA_TOLERANCE * np.abs(principal).max():
        fields.warn(f"{where}.inertia", f"violates the triangle inequality (principal moments {_moments(principal)}: "
                                        "the largest exceeds the sum of the other two)")
    largest = max(float(principal[2]), 0.0)
    if link.mass > 0.0 and size > 0.0 and largest > link.mass * GYRATION_FACTOR ** 2 * size * size:
        gyration = math.sqrt(largest) / math.sqrt(link.mass)  # no overflow for a tiny mass
        fields.warn(f"{where}.inertia",
                    f"radius of gyration sqrt(I/m) = {gyration:.3g} m is over {GYRATION_FACTOR:g} times the "
                    f"robot's size {size:.3g} m (an inertia in kg mm^2 or g cm^2?)")


@dataclass(frozen=True)
class _Fields:
    """Typed field readers that raise RobotFileError with the field's dotted name, and the
    warnings collected while reading."""

    path: Path
    warnings: list[RobotFileWarning] = field(default_factory=list)

    def warn(self, field_name: str, reason: str) -> None:
        self.warnings.append(RobotFileWarning(str(self.path), field_name, reason))

    def _get(self, table: dict, key: str, where: str):
        if key not in table:
            raise RobotFileError(self.path, _dotted(where, key), "missing")
        return table[key]

    def no_unknown(self, table: dict, known: set[str], where: str) -> None:
        """Reject the first (alphabetically) key of `table` not in `known`."""
        for key in sorted(set(table) - known):
            shown = key if BARE_KEY.match(key) and len(key) <= SHOWN_CHARACTERS else _shown(key)
            raise RobotFileError(self.path, _dotted(where, shown), f"unknown field (expected one of {sorted(known)})")

    def string(self, table: dict, key: str, where: str = "") -> str:
        value = self._get(table, key, where)
        if not isinstance(value, str):
            raise RobotFileError(self.path, _dotted(where, key), f"must be a string, got {type(value).__name__}")
        return value

    def choice(self, table: dict, key: str, options: tuple[str, ...], where: str = "") -> str:
        value = self.string(table, key, where)
        if value not in options:
            raise RobotFileError(self.path, _dotted(where, key),
                                 f"unknown value {_shown(value)} (expected one of {list(options)})")
        return value

    def number(self, table: dict, key: str, where: str = "") -> float:
        return self._finite(self._get(table, key, where), _dotted(where, key))

    def _finite(self, value: object, field_name: str) -> float:
        """`value` as a float, if it is a TOML integer or float (not a boolean) of magnitude at
        most MAX_MAGNITUDE."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise RobotFileError(self.path, field_name, f"must be a number, got {type(value).__name__}")
        if isinstance(value, float) and not math.isfinite(value):
            raise RobotFileError(self.path, field_name, f"must be finite, got {value}")
        if abs(value) > MAX_MAGNITUDE:  # exact for integers of any size
            shown = f"{value:.3g}" if isinstance(value, float) else f"an integer of {len(str(abs(value)))} digits"
            raise RobotFileError(self.path, field_name, f"must be at most {MAX_MAGNITUDE:g} in magnitude, got {shown}")
        return float(value)

    def positive(self, table: dict, key: str, where: str = "") -> float:
        value = self.number(table, key, where)
        if value <= 0.0:
            raise RobotFileError(self.path, _dotted(where, key), f"must be positive, got {value}")
        return value

    def non_negative(self, table: dict, key: str, where: str = "") -> float:
        value = self.number(table, key, where)
        if value < 0.0:
            raise RobotFileError(self.path, _dotted(where, key), f"must not be negative, got {value}")
        return value

    def vector(self, table: dict, key: str, size: int, where: str = "") -> tuple[float, ...]:
        value = self._get(table, key, where)
        if not isinstance(value, list) or len(value) != size:
            raise RobotFileError(self.path, _dotted(where, key), f"must be a list of {size} numbers")
        return tuple(self._finite(item, _dotted(where, f"{key}[{k}]")) for k, item in enumerate(value))

    def angles(self, table: dict, key: str, size: int, where: str = "") -> tuple[sp.Expr, ...]:
        """A list of `size` angles, each read like `angle`."""
        value = self._get(table, key, where)
        if not isinstance(value, list) or len(value) != size:
            raise RobotFileError(self.path, _dotted(where, key), f"must be a list of {size} angles "
                                                                 "(numbers in rad or 'k*pi/n' strings)")
        return tuple(self.angle({f"{key}[{k}]": item}, f"{key}[{k}]", where) for k, item in enumerate(value))

    def angle(self, table: dict, key: str, where: str = "") -> sp.Expr:
        """A number (rad), or an exact string 'k*pi/n' such as '-pi/2', 'pi', '3*pi/4'.

        Only the string form is exact (cos(-pi/2) = 0). A number is kept as the float it is,
        never snapped to a nearby multiple of pi: 1.5707963267948966 gives cos = 6.1e-17,
        which is what that float means; write "pi/2" for the exact right angle."""
        value = self._get(table, key, where)
        if isinstance(value, str):
            match = ANGLE_PATTERN.match(value)
            if not match:
                raise RobotFileError(self.path, _dotted(where, key), f"{_shown(value)} is not a number or 'k*pi/n'")
            sign, k, n = match.groups()
            if len(k or "") > ANGLE_DIGITS or len(n or "") > ANGLE_DIGITS:
                raise RobotFileError(self.path, _dotted(where, key),
                                     f"{_shown(value)}: k and n of 'k*pi/n' have at most {ANGLE_DIGITS} digits")
            if n is not None and int(n) == 0:
                raise RobotFileError(self.path, _dotted(where, key), f"{_shown(value)} divides by zero")
            ratio = sp.Rational(int(k or 1), int(n or 1)) * (-1 if sign == "-" else 1)
            return ratio * sp.pi
        number = self.number(table, key, where)
        return sp.Integer(0) if number == 0.0 else sp.Float(number, 17)


def _dotted(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key
