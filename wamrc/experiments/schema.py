"""Experiment files: the TOML schema of `python -m wamrc run EXPERIMENT.toml` and its validation.

    name = "thesis_B_rc"        # optional; default: the file's stem
    robot = "wam7"              # a shipped robot (wam7, panda, ur5, ...) or a robot-file path
    duration = 60.0             # simulated time [s]
    sample_time = 0.001         # controller period Ts [s] (a multiple of the plant step)
    log = false                 # true: also write signals.csv (t, r, q, qd, q_m, qd_m, nu, tau, tau_applied)

    [reference]                 # exactly one of:
    trajectory = "B"            #   the thesis' trajectory A (eqs. 181-187) or B (eqs. 188-194)
    # [[reference.joint]]       #   one PeriodicReference per joint (wamrc.trajectories):
    # period = 1.0              #     L_Ref [s]; offset, amplitude [rad]; harmonics = [[k, c_k, phi_k], ...];
    # offset = 0.75             #     offset_start, oscillation_start [s] (omit: always on); ramp_duration [s]
    # csv = "task.csv"          #   one period of samples: columns t, then one per joint [rad], t from 0;
    # period = 1.0              #     the period [s] (a periodic cubic spline gives r, r', r'')
    # excitation = "EXC.toml"   #   a Fourier excitation (wamrc.identification.excitation), r, r', r''
                                #     analytic; its period is the file's
    # [reference.cartesian]     #   the tool traces a closed curve in a plane (wamrc.experiments.cartesian),
    # shape = "circle"          #     "circle" | "figure-eight"; center = [x, y, z] [m], base frame; radius [m];
    # center = [0.6, 0.0, 0.2]  #     normal = [nx, ny, nz] of the plane (default [0, 0, 1]); period [s];
    # radius = 0.1              #     posture = [q1, ...] [rad]: where the damped least-squares IK starts and
    # period = 1.0              #     where it pulls the arm's redundancy; joints from the generated kinematics
    # posture = [0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0]

    [controller]
    law = "rc"                  # "rc" | "ct" on every joint, or one per joint: ["ct", "rc", ...]
    gains = "thesis"            # "thesis" (CT 64/16, RC eq. 140 section 5.2), "design" (the LMI of
                                # eqs. 141-167 for this loop), or a table of numbers (below)
    # [controller.gains]        # any of ct_kp, ct_kd, rc_kp, rc_kd, rc_krc: one number or one per
    # ct_kp = 64.0              # joint; unset ones are the thesis'
    # [controller.design]       # options of the LMI design (wamrc.design.lmi.DesignSpec): beta,
    # method = "as-built"       # state_weight = [e1, e2, e3], input_weight; method "guaranteed-cost"
    # gain_margin = 2.0         # (the thesis') or "as-built": the least input weight whose gains
                                # decay at beta and keep gain_margin (default 2, 6 dB) in the loops
                                # as built: 1 kHz and 500 Hz with one sample of latency and a
                                # differenced velocity, and this experiment's own (runner._design)
    period = 1.0                # L_Ref the RC's delay is designed for [s] (default: the reference's)
    cutoff = 62.83185307179586  # wc of the RC filter [rad/s] (default 20 pi)
    anti_windup = true          # the RC stops learning while the torque is saturated
    precision = "double"        # "double" | "float" (the single-precision controller build)
    model = "FILE.toml"         # the robot file of the controller's nominal model (default: the
                                # plant's); same joints, DH and gravity as the plant's robot. The
                                # description and scale factors of [imperfections] apply to it
    drives = false              # true: M^ includes the model file's rotor inertias and its friction
                                # tau_f(qd_m) is added (gen.drives; its drive-model run-time-parameter C)

    [plant]
    integrator = "Euler"        # MuJoCo integrator: Euler | implicitfast | RK4 | implicit
    timestep = 0.0001           # plant step [s]
    friction = [0.0, 0.0]       # d0, d1 of eq. 169 [N m s/rad]
    rotor_inertia = false       # the robot file's rotor_inertia as MuJoCo joint armature
    joint_friction = false      # the robot file's viscous and coulomb as MuJoCo damping, frictionloss

    [imperfections]             # each optional, default off (wamrc.experiments.imperfections)
    encoder_counts = 4096       # counts per motor revolution; transmission = [R_1, ...] (default: robot file)
    velocity_cutoff = 50.0      # [Hz]: qd from the low-passed finite difference of the measured q
                                # (inf: the plain backward difference)
    position_noise = 0.0        # std [rad];  velocity_noise = 0.0: std [rad/s]
    saturation = false          # torque limited to the robot file's effort
    description = "D0"          # controller's model: D0-D3; link_scale = [N factors]; parameter_scale = [10 N]
    period_mismatch = 0.0       # the task runs at (1 + this) L_Ref
    actuator_delay = 0          # samples
    jitter = 0.0                # max offset of the sampling instant [s]
    missed_steps = 0.0          # probability per sample
    rounding = 0                # k >= 1: r, r', r'' each one unit in the last place off, pattern k (another machine's bits)
    seed = 0                    # of the random sequences
    # [imperfections.payload]   # mass [kg], com = [x, y, z] [m] and inertia = [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]
    # mass = 1.0                # [kg m^2] about the COM, in the last link's DH frame

`load_experiment(path)` returns an `ExperimentSpec`; everything that needs the robot (joint
count, limits, transmissions, effort) is checked by wamrc.experiments.runner.resolve, before the
design or the rollout starts. A bad file raises ExperimentError, one line naming the file, the
field and the reason. The file must be a regular file of at most MAX_FILE_BYTES with a UTF-8
path (gen.files.read_text: a FIFO, a device or a directory is refused without blocking); the
CSV references, excitations and model files it names are read the same way. `name` (default:
the file's stem, made safe by `safe_name`) names the output folder OUT/NAME, so it must match
NAME_PATTERN: letters, digits and `_ . , = + -`, starting with a letter or digit, at most
MAX_NAME_LENGTH characters (no `/`, `..` or NUL: the folder is always inside OUT). Every
number is finite and at most MAX_MAGNITUDE in size (no integer of a thousand digits), the
actuator delay at most MAX_ACTUATOR_DELAY samples, a joint's harmonics at most MAX_HARMONICS of
numbers k at most MAX_HARMONIC;
the payload's inertia is a physical tensor (positive semi-definite, triangle inequality).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from gen.files import MEBIBYTE, UnreadableFile, one_line, read_text, shown
from gen.robot import INERTIA_TOLERANCE, MAX_MAGNITUDE, principal_moments
from wamrc.control.repetitive import SAMPLE_TIME, THESIS_CUTOFF
from wamrc.design.stability import MAX_LATENCY
from wamrc.experiments.cartesian import SHAPES, CartesianPath
from wamrc.experiments.imperfections import Imperfections, Payload
from wamrc.plant.mjcf import INTEGRATORS
from wamrc.trajectories import POL5_DURATION, PeriodicReference

EXPERIMENTS_DIR = Path(__file__).with_name("files")
"""The shipped experiment files (the thesis' Case 2 runs, the robustness study's base) and sweep
files (named sweep_*.toml)."""
SWEEP_PREFIX = "sweep_"
LAWS = ("rc", "ct")
GAIN_SOURCES = ("thesis", "design")
GAIN_FIELDS = ("ct_kp", "ct_kd", "rc_kp", "rc_kd", "rc_krc")
DESIGN_FIELDS = ("beta", "state_weight", "input_weight", "method", "gain_margin")
PRECISIONS = ("double", "float")
DESCRIPTIONS = ("D0", "D1", "D2", "D3")
CARTESIAN_FIELDS = ("shape", "center", "radius", "period", "normal", "posture")
MAX_FILE_BYTES = MEBIBYTE
"""An experiment or sweep file is at most 1 MiB (the shipped ones are below 1 KiB)."""
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.,=+-]*\Z")
MAX_NAME_LENGTH = 64
MAX_ACTUATOR_DELAY = MAX_LATENCY
"""Samples (1 s at 1 kHz): the delay is a C int, a buffer of that many torques, and the latency
of the loop's certificate (wamrc.design.stability)."""
MAX_HARMONIC = 10_000
"""The largest harmonic number k of a [[reference.joint]] (10 kHz at a 1 s period)."""
MAX_HARMONICS = 100
"""Harmonics [k, c_k, phi_k] of one [[reference.joint]]."""


class ExperimentError(ValueError):
    """An experiment that cannot run; the message is one line: `file: field: reason`."""

    def __init__(self, source: Path | str | None, field_name: str, reason: str):
        self.source, self.field, self.reason = source, field_name, reason
        super().__init__(one_line(f"{source or 'experiment'}: {field_name}: {reason}"))


@dataclass(frozen=True)
class CartesianSpec:
    """A Cartesian periodic reference of the tool (wamrc.experiments.cartesian): its path and the
    posture the inverse kinematics starts from and pulls the redundancy towards."""

    path: CartesianPath
    posture: tuple[float, ...]


@dataclass(frozen=True)
class ReferenceSpec:
    """Exactly one of: a thesis trajectory, per-joint periodic references, a CSV period, a
    Fourier excitation or a Cartesian path of the tool."""

    trajectory: str | None = None
    joints: tuple[PeriodicReference, ...] | None = None
    csv: Path | None = None
    period: float | None = None
    excitation: Path | None = None
    cartesian: CartesianSpec | None = None


@dataclass(frozen=True)
class ControllerSpec:
    """Per-joint laws, gains (a source or explicit numbers) and the RC's loop settings."""

    law: str | tuple[str, ...] = "rc"
    gains: str = "thesis"
    explicit: tuple[tuple[str, float | tuple[float, ...]], ...] = ()
    design: tuple[tuple[str, Any], ...] = ()
    period: float | None = None
    cutoff: float = THESIS_CUTOFF
    anti_windup: bool = True
    precision: str = "double"
    model: Path | None = None
    drives: bool = False


@dataclass(frozen=True)
class PlantSpec:
    """The MuJoCo plant's integrator, step, joint friction (eq. 169) and the robot file's drive
    model (wamrc.plant.mjcf.PlantOptions rotor_inertia, joint_friction)."""

    integrator: str = "Euler"
    timestep: float = 1e-4
    friction: tuple[float, float] = (0.0, 0.0)
    rotor_inertia: bool = False
    joint_friction: bool = False


@dataclass(frozen=True)
class ExperimentSpec:
    """One experiment file (module docstring)."""

    name: str
    robot: str = "wam7"
    reference: ReferenceSpec = ReferenceSpec(trajectory="A")
    controller: ControllerSpec = ControllerSpec()
    plant: PlantSpec = PlantSpec()
    imperfections: Imperfections = Imperfections()
    duration: float = 60.0
    sample_time: float = SAMPLE_TIME
    log: bool = False
    source: Path | None = field(default=None, compare=False)

    def error(self, field_name: str, reason: str) -> ExperimentError:
        """The ExperimentError of this experiment's `field_name`."""
        return ExperimentError(self.source or self.name, field_name, reason)

    def with_imperfections(self, **changes: Any) -> "ExperimentSpec":
        """A copy with some imperfections changed."""
        return replace(self, imperfections=replace(self.imperfections, **changes))


def safe_name(text: str) -> str:
    """`text` made a valid experiment name (NAME_PATTERN): every run of other characters becomes
    one '_', leading punctuation is dropped, the result cut to MAX_NAME_LENGTH ("experiment" if
    nothing is left)."""
    name = re.sub(r"[^A-Za-z0-9_.,=+-]+", "_", text).lstrip("_.,=+-")[:MAX_NAME_LENGTH]
    return name or "experiment"


def check_name(name: str) -> str | None:
    """Why `name` cannot be an experiment's name (an output folder inside OUT), or None."""
    if len(name) > MAX_NAME_LENGTH:
        return f"must have at most {MAX_NAME_LENGTH} characters, got {len(name)} ({shown(name)})"
    if not NAME_PATTERN.match(name):
        return (f"{shown(name)} is not a folder name of letters, digits and _ . , = + - starting with a letter or "
                "digit (the output folder OUT/NAME)")
    return None


class _Table:
    """Typed reads of one TOML table, each failure an ExperimentError naming the dotted field."""

    def __init__(self, source: Path | str, data: dict, prefix: str = ""):
        self.source, self.data, self.prefix = source, data, prefix

    def error(self, key: str, reason: str) -> ExperimentError:
        return ExperimentError(self.source, self.prefix + key, reason)

    def known(self, keys: set[str] | tuple[str, ...]) -> None:
        for key in sorted(self.data):
            if key not in keys:
                raise self.error(key if len(key) <= 40 else shown(key), f"unknown field (expected one of {sorted(keys)})")

    def table(self, key: str) -> "_Table":
        value = self.data.get(key, {})
        if not isinstance(value, dict):
            raise self.error(key, f"must be a table, got {shown(value)}")
        return _Table(self.source, value, f"{self.prefix}{key}.")

    def finite(self, key: str, value: object) -> float:
        """`value` as a float if it is a TOML number (not a boolean), finite and at most
        MAX_MAGNITUDE in size (checked before the conversion, so a huge integer is refused)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                (isinstance(value, float) and not math.isfinite(value)):
            raise self.error(key, f"must be a finite number, got {shown(value)}")
        if abs(value) > MAX_MAGNITUDE:
            size = f"{value:.3g}" if isinstance(value, float) else f"an integer of {len(str(abs(value)))} digits"
            raise self.error(key, f"must be at most {MAX_MAGNITUDE:g} in magnitude, got {size}")
        return float(value)

    def number(self, key: str, default: float | None = None, *, positive: bool = False,
               minimum: float | None = None, maximum: float | None = None) -> float | None:
        value = self.data.get(key, default)
        if value is None:
            return None
        number = self.finite(key, value)
        if positive and not number > 0:
            raise self.error(key, f"must be positive, got {shown(value)}")
        if minimum is not None and number < minimum:
            raise self.error(key, f"must be at least {minimum:g}, got {shown(value)}")
        if maximum is not None and number > maximum:
            raise self.error(key, f"must be at most {maximum:g}, got {shown(value)}")
        return number

    def integer(self, key: str, default: int | None = None, *, minimum: int = 0,
                maximum: int | None = None) -> int | None:
        value = self.data.get(key, default)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.error(key, f"must be an integer >= {minimum}, got {shown(value)}")
        if value > (maximum if maximum is not None else MAX_MAGNITUDE):
            limit = maximum if maximum is not None else f"{MAX_MAGNITUDE:g}"
            raise self.error(key, f"must be at most {limit}, got {shown(value)}")
        return value

    def boolean(self, key: str, default: bool) -> bool:
        value = self.data.get(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, got {shown(value)}")
        return value

    def choice(self, key: str, choices: tuple[str, ...], default: str | None) -> str | None:
        value = self.data.get(key, default)
        if value is not None and (not isinstance(value, str) or value not in choices):
            raise self.error(key, f"unknown value {shown(value)} (expected one of {list(choices)})")
        return value

    def string(self, key: str, default: str | None = None) -> str | None:
        value = self.data.get(key, default)
        if value is not None and (not isinstance(value, str) or not value):
            raise self.error(key, f"must be a non-empty string, got {shown(value)}")
        return value

    def path(self, key: str, base: Path) -> Path | None:
        """A file named by the experiment, relative to its folder: a non-empty string without NUL."""
        value = self.string(key)
        if value is None:
            return None
        if "\0" in value:
            raise self.error(key, f"{shown(value)} contains a NUL character")
        return base / value

    def numbers(self, key: str, length: int | None = None, *, positive: bool = False,
                minimum: float | None = None) -> tuple[float, ...] | None:
        value = self.data.get(key)
        if value is None:
            return None
        if not isinstance(value, list) or not value or (length is not None and len(value) != length):
            count = f"{length} numbers" if length is not None else "a non-empty list of numbers"
            raise self.error(key, f"must be {count}, got {shown(value)}")
        result = tuple(self.finite(f"{key}[{k}]", item) for k, item in enumerate(value))
        for item in result:
            if (positive and not item > 0) or (minimum is not None and item < minimum):
                kind = "positive " if positive else f">= {minimum:g} "
                raise self.error(key, f"every entry must be a finite {kind}number, got {item!r}")
        return result

    def number_or_numbers(self, key: str, **bounds: Any) -> float | tuple[float, ...] | None:
        value = self.data.get(key)
        return self.numbers(key, **bounds) if isinstance(value, list) else self.number(key, **bounds)


TOP_FIELDS = {"name", "robot", "duration", "sample_time", "log", "reference", "controller", "plant", "imperfections"}


def shipped_experiments() -> list[str]:
    """The names of the shipped experiment files (not the sweeps)."""
    return sorted(path.stem for path in EXPERIMENTS_DIR.glob("*.toml") if not path.stem.startswith(SWEEP_PREFIX))


def shipped_sweeps() -> list[str]:
    """The names of the shipped sweep files (sweep_*.toml)."""
    return sorted(path.stem for path in EXPERIMENTS_DIR.glob(f"{SWEEP_PREFIX}*.toml"))


def shipped_path(path: str | Path, names: list[str], kind: str) -> Path:
    """`path`, or the shipped file it names (a bare name, with or without .toml, that is not a
    file here); a missing file is an ExperimentError listing the shipped `kind` files."""
    path = Path(path)
    stem = path.name.removesuffix(".toml")
    if not path.exists() and len(path.parts) == 1:
        if stem in names:
            return EXPERIMENTS_DIR / f"{stem}.toml"
        other = shipped_sweeps() if kind == "experiment" else shipped_experiments()
        if stem in other:
            command = "sweep" if kind == "experiment" else "run"
            raise ExperimentError(path, "file", f"is a shipped {'sweep' if command == 'sweep' else 'experiment'} file, "
                                                f"not {'an' if kind == 'experiment' else 'a'} {kind}: run it with "
                                                f"python -m wamrc {command} {stem}")
    if not path.exists() and not path.is_symlink():
        raise ExperimentError(path, "file", f"No such file or directory (give {'an' if kind == 'experiment' else 'a'} "
                                            f"{kind} file, or a shipped one: {', '.join(names)})")
    return path


def load_experiment(path: str | Path) -> ExperimentSpec:
    """Read an experiment file: a path, or the name of a shipped one (wamrc/experiments/files/NAME.toml)."""
    path = shipped_path(path, shipped_experiments(), "experiment")
    return parse_experiment(read_toml(path), path)


def read_toml(path: Path) -> dict:
    """The TOML document of an experiment or sweep file (module docstring: a regular file of at
    most MAX_FILE_BYTES); ExperimentError naming the file if it cannot be read or is not TOML."""
    try:
        return tomllib.loads(read_text(path, MAX_FILE_BYTES))
    except UnreadableFile as error:
        raise ExperimentError(path, "file", error.reason) from None
    except RecursionError:
        raise ExperimentError(path, "file", "not valid TOML (arrays or tables nested too deeply)") from None
    except ValueError as error:  # tomllib.TOMLDecodeError, or an integer of over 4300 digits
        raise ExperimentError(path, "file", f"not valid TOML ({error})") from None


def parse_experiment(data: dict, source: Path | str = "experiment") -> ExperimentSpec:
    """The ExperimentSpec of a parsed TOML document (relative CSV paths: from the file's folder)."""
    top = _Table(source, data)
    top.known(TOP_FIELDS)
    base = Path(source).parent if isinstance(source, Path) else Path(".")
    name = top.string("name", safe_name(Path(source).stem) if isinstance(source, Path) else "experiment")
    problem = check_name(name)
    if problem:
        raise top.error("name", problem)
    robot = top.string("robot", "wam7")
    if "\0" in robot:
        raise top.error("robot", f"{shown(robot)} contains a NUL character")
    return ExperimentSpec(
        name=name, robot=robot,
        reference=_reference(top.table("reference"), base),
        controller=_controller(top.table("controller"), base),
        plant=_plant(top.table("plant")),
        imperfections=_imperfections(top.table("imperfections")),
        duration=top.number("duration", 60.0, positive=True),
        sample_time=top.number("sample_time", SAMPLE_TIME, positive=True),
        log=top.boolean("log", False),
        source=Path(source) if isinstance(source, Path) else None,
    )


def _reference(table: _Table, base: Path) -> ReferenceSpec:
    table.known({"trajectory", "joint", "csv", "period", "excitation", "cartesian"})
    given = [key for key in ("trajectory", "joint", "csv", "excitation", "cartesian") if key in table.data]
    if len(given) != 1:
        raise table.error("", f"give exactly one of trajectory, [[reference.joint]], csv, excitation or "
                              f"[reference.cartesian], got {given or 'none'}")
    if "cartesian" in table.data:
        if "period" in table.data:
            raise table.error("period", "give the Cartesian path's period in [reference.cartesian]")
        return ReferenceSpec(cartesian=_cartesian(table.table("cartesian")))
    if "excitation" in table.data:
        if "period" in table.data:
            raise table.error("period", "an excitation file gives its own period")
        return ReferenceSpec(excitation=table.path("excitation", base))
    if "trajectory" in table.data:
        if "period" in table.data:
            raise table.error("period", "the thesis' trajectories have L_Ref = 1 s (use "
                                        "imperfections.period_mismatch to run them at another period)")
        return ReferenceSpec(trajectory=table.choice("trajectory", ("A", "B"), None))
    if "csv" in table.data:
        period = table.number("period", positive=True)
        if period is None:
            raise table.error("period", "missing: a CSV reference needs its period [s]")
        return ReferenceSpec(csv=table.path("csv", base), period=period)
    rows = table.data["joint"]
    if not isinstance(rows, list) or not all(isinstance(row, dict) for row in rows) or not rows:
        raise table.error("joint", "must be an array of tables [[reference.joint]]")
    if "period" in table.data:
        raise table.error("period", "each [[reference.joint]] has its own period")
    return ReferenceSpec(joints=tuple(_joint(_Table(table.source, row, f"{table.prefix}joint[{i + 1}]."))
                                      for i, row in enumerate(rows)))


def _joint(joint: _Table) -> PeriodicReference:
    """One [[reference.joint]]: period, offset, amplitude, harmonics [[k, c_k, phi_k], ...], the
    blends' starts and ramp duration."""
    joint.known({f.name for f in fields(PeriodicReference)})
    period = joint.number("period", positive=True)
    if period is None:
        raise joint.error("period", "missing")
    harmonics = joint.data.get("harmonics", [[1, 1.0, 0.0]])
    if not isinstance(harmonics, list) or not 1 <= len(harmonics) <= MAX_HARMONICS:
        raise joint.error("harmonics", f"must be a list of 1 to {MAX_HARMONICS} [k, c_k, phi_k], got {shown(harmonics)}")
    triples = []
    for i, harmonic in enumerate(harmonics):
        where = f"harmonics[{i}]"
        if not isinstance(harmonic, list) or len(harmonic) != 3:
            raise joint.error(where, f"must be [k, c_k, phi_k], got {shown(harmonic)}")
        k = harmonic[0]
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= MAX_HARMONIC:
            raise joint.error(where, f"k must be an integer from 1 to {MAX_HARMONIC}, got {shown(k)}")
        triples.append((k, joint.finite(where, harmonic[1]), joint.finite(where, harmonic[2])))
    return PeriodicReference(period=period, offset=joint.number("offset", 0.0),
                             amplitude=joint.number("amplitude", 0.0), harmonics=tuple(triples),
                             offset_start=joint.number("offset_start"),
                             oscillation_start=joint.number("oscillation_start"),
                             ramp_duration=joint.number("ramp_duration", POL5_DURATION, positive=True))


def _cartesian(table: _Table) -> CartesianSpec:
    """[reference.cartesian]: shape, center, radius, period and posture required, normal optional;
    what needs the robot (the posture's length and limits, reachability) is checked by the runner."""
    table.known(CARTESIAN_FIELDS)
    for key in ("shape", "center", "radius", "period", "posture"):
        if key not in table.data:
            raise table.error(key, "missing")
    normal = table.numbers("normal", 3) or (0.0, 0.0, 1.0)
    if math.hypot(*normal) == 0.0:
        raise table.error("normal", f"must not be zero, got {list(normal)}")
    path = CartesianPath(shape=table.choice("shape", SHAPES, None), center=table.numbers("center", 3),
                         radius=table.number("radius", positive=True), period=table.number("period", positive=True),
                         normal=normal)
    return CartesianSpec(path, table.numbers("posture"))


def _controller(table: _Table, base: Path) -> ControllerSpec:
    table.known({"law", "gains", "design", "period", "cutoff", "anti_windup", "precision", "model", "drives"})
    law = table.data.get("law", "rc")
    if isinstance(law, list):
        if not law or not all(isinstance(item, str) and item in LAWS for item in law):
            raise table.error("law", f"each entry must be one of {list(LAWS)}, got {shown(law)}")
        law = tuple(law)
    elif not isinstance(law, str) or law not in LAWS:
        raise table.error("law", f"unknown value {shown(law)} (expected one of {list(LAWS)} or one per joint)")
    gains = table.data.get("gains", "thesis")
    explicit: tuple = ()
    if isinstance(gains, dict):
        numbers = table.table("gains")
        numbers.known(GAIN_FIELDS)
        explicit = tuple((key, numbers.number_or_numbers(key)) for key in GAIN_FIELDS if key in gains)
        gains = "explicit"
    elif not isinstance(gains, str) or gains not in GAIN_SOURCES:
        raise table.error("gains", f"unknown value {shown(gains)} (expected one of {list(GAIN_SOURCES)} or a table "
                                   f"of {', '.join(GAIN_FIELDS)})")
    return ControllerSpec(law=law, gains=gains, explicit=explicit, design=_design(table, gains),
                          period=table.number("period", positive=True),
                          cutoff=table.number("cutoff", THESIS_CUTOFF, positive=True),
                          anti_windup=table.boolean("anti_windup", True),
                          precision=table.choice("precision", PRECISIONS, "double"),
                          model=table.path("model", base), drives=table.boolean("drives", False))


def _design(table: _Table, gains: str) -> tuple[tuple[str, Any], ...]:
    """The [controller.design] options (the design checks their combination before it solves:
    wamrc.experiments.runner.design_spec)."""
    design = table.table("design")
    design.known(DESIGN_FIELDS)
    if design.data and gains != "design":
        raise table.error("design", 'only with gains = "design"')
    options = []
    if "beta" in design.data:
        options.append(("beta", design.number("beta", minimum=0.0)))
    if "state_weight" in design.data:
        options.append(("state_weight", design.numbers("state_weight", 3, minimum=0.0)))
    if "input_weight" in design.data:
        options.append(("input_weight", design.number("input_weight", positive=True)))
    if "method" in design.data:
        options.append(("method", design.string("method")))
    if "gain_margin" in design.data:
        if design.data.get("method") != "as-built":
            raise design.error("gain_margin", 'only with method = "as-built"')
        options.append(("gain_margin", design.number("gain_margin", minimum=1.0)))
    return tuple(options)


def _plant(table: _Table) -> PlantSpec:
    table.known({"integrator", "timestep", "friction", "rotor_inertia", "joint_friction"})
    return PlantSpec(integrator=table.choice("integrator", INTEGRATORS, "Euler"),
                     timestep=table.number("timestep", 1e-4, positive=True),
                     friction=table.numbers("friction", 2, minimum=0.0) or (0.0, 0.0),
                     rotor_inertia=table.boolean("rotor_inertia", False),
                     joint_friction=table.boolean("joint_friction", False))


def _imperfections(table: _Table) -> Imperfections:
    known = {f.name for f in fields(Imperfections)}
    table.known(known)
    return Imperfections(
        encoder_counts=table.integer("encoder_counts", minimum=1),
        transmission=table.numbers("transmission", positive=True),
        velocity_cutoff=_cutoff(table, "velocity_cutoff"),
        position_noise=table.number("position_noise", 0.0, minimum=0.0),
        velocity_noise=table.number("velocity_noise", 0.0, minimum=0.0),
        saturation=table.boolean("saturation", False),
        payload=_payload(table) if "payload" in table.data else None,
        description=table.choice("description", DESCRIPTIONS, "D0"),
        link_scale=table.numbers("link_scale", positive=True),
        parameter_scale=table.numbers("parameter_scale", positive=True),
        period_mismatch=table.number("period_mismatch", 0.0, minimum=-0.5, maximum=0.5),
        actuator_delay=table.integer("actuator_delay", 0, maximum=MAX_ACTUATOR_DELAY),
        jitter=table.number("jitter", 0.0, minimum=0.0),
        missed_steps=table.number("missed_steps", 0.0, minimum=0.0, maximum=0.5),
        rounding=table.integer("rounding", 0, minimum=0),
        seed=table.integer("seed", 0),
    )


def _payload(table: _Table) -> Payload:
    """[imperfections.payload]: a mass >= 0, its COM and a physical inertia tensor about it
    (gen.robot's rule: positive semi-definite to INERTIA_TOLERANCE; here also the triangle
    inequality, which MuJoCo needs of the combined body)."""
    body = table.table("payload")
    body.known({"mass", "com", "inertia"})
    mass = body.number("mass", minimum=0.0)
    if mass is None:
        raise body.error("mass", "missing")
    inertia = body.numbers("inertia", 6) or (0.0,) * 6
    principal = principal_moments(inertia)
    scale = float(np.abs(principal).max()) if any(inertia) else 0.0
    moments = [float(f"{value:.6g}") for value in principal]
    if principal[0] < -INERTIA_TOLERANCE * scale:
        raise body.error("inertia", f"not positive semi-definite (principal moments {moments})")
    if principal[2] > principal[0] + principal[1] + INERTIA_TOLERANCE * scale:
        raise body.error("inertia", f"violates the triangle inequality (principal moments {moments}: the largest "
                                    "exceeds the sum of the other two): not a rigid body")
    return Payload(mass, body.numbers("com", 3) or (0.0, 0.0, 0.0), inertia)


def _cutoff(table: _Table, key: str) -> float | None:
    """A positive cut-off [Hz], or inf (no low-pass)."""
    value = table.data.get(key)
    if isinstance(value, float) and value == math.inf:
        return value
    return table.number(key, positive=True)


def spec_to_toml(spec: ExperimentSpec) -> dict:
    """The TOML document (as a dict) of `spec`, for the sweep's records (round-trips through
    parse_experiment)."""
    controller = spec.controller
    document: dict[str, Any] = {"name": spec.name, "robot": spec.robot, "duration": spec.duration,
                                "sample_time": spec.sample_time, "log": spec.log}
    reference = spec.reference
    if reference.trajectory:
        document["reference"] = {"trajectory": reference.trajectory}
    elif reference.csv:
        document["reference"] = {"csv": str(reference.csv), "period": reference.period}
    elif reference.excitation:
        document["reference"] = {"excitation": str(reference.excitation)}
    elif reference.cartesian:
        path = reference.cartesian.path
        document["reference"] = {"cartesian": {
            "shape": path.shape, "center": list(path.center), "radius": path.radius, "period": path.period,
            "normal": list(path.normal), "posture": list(reference.cartesian.posture)}}
    else:
        document["reference"] = {"joint": [_without_none({f.name: getattr(j, f.name) for f in fields(j)})
                                           for j in reference.joints]}
        for joint in document["reference"]["joint"]:
            joint["harmonics"] = [list(h) for h in joint["harmonics"]]
    gains: Any = controller.gains if controller.gains != "explicit" else {
        key: list(value) if isinstance(value, tuple) else value for key, value in controller.explicit}
    document["controller"] = _without_none({
        "law": list(controller.law) if isinstance(controller.law, tuple) else controller.law, "gains": gains,
        "period": controller.period, "cutoff": controller.cutoff, "anti_windup": controller.anti_windup,
        "precision": controller.precision, "model": str(controller.model) if controller.model else None,
        "drives": controller.drives})
    if controller.design:
        document["controller"]["design"] = {key: list(v) if isinstance(v, tuple) else v for key, v in controller.design}
    document["plant"] = {"integrator": spec.plant.integrator, "timestep": spec.plant.timestep,
                         "friction": list(spec.plant.friction), "rotor_inertia": spec.plant.rotor_inertia,
                         "joint_friction": spec.plant.joint_friction}
    imperfections = {f.name: getattr(spec.imperfections, f.name) for f in fields(Imperfections)}
    payload = imperfections.pop("payload")
    imperfections = {key: list(value) if isinstance(value, tuple) else value
                     for key, value in _without_none(imperfections).items()}
    if payload is not None:
        imperfections["payload"] = {"mass": payload.mass, "com": list(payload.com), "inertia": list(payload.inertia)}
    document["imperfections"] = imperfections
    return document


def _without_none(mapping: dict) -> dict:
    return {key: value for key, value in mapping.items() if value is not None}
