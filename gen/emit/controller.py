"""Render NAME_controller.h / NAME_controller.c from templates/ (Jinja2): the CT / RC controller
of wamrc.control as an allocation-free C99 library over the generated dynamics, with its
supervisor, fault reactions and sample clock.

The defaults compiled into NAME_controller_default_config are the thesis' (taken from
wamrc.control, the Python reference), the robot file's effort, position and velocity limits,
and the safety defaults below, each derived from the robot file where it depends on the robot.
A limit the robot file does not give is NaN, "not configured": init refuses it until the
integrator sets it or passes NAME_UNLIMITED. The layout of the configuration, status and state
structs is CONFIG_FIELDS / STATUS_FIELDS / STATE_FIELDS: the template declares them from these
lists and the Python binding (wamrc.control.firmware) mirrors them from the same lists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gen
from gen.emit.c_code import _environment, regenerate_command
from gen.emit.instructions import c_literal
from gen.model import SymbolicModel
from gen.robot import PARAMETERS_PER_LINK, Link
from wamrc.control.computed_torque import gains_from_settling_time
from wamrc.control.gains import THESIS_GAINS
from wamrc.control.repetitive import SAMPLE_TIME, THESIS_CUTOFF, THESIS_DELAY

SAFE_DAMPING = 10.0
"""Damping of the DAMP reaction [1/s]: joint speeds decay with a 0.1 s time constant."""
TRANSFER_TIME = 0.05
"""Bumpless transfer [s]: after set_mode a joint's torque moves by at most effort Ts /
TRANSFER_TIME per sample, so a full swing from -effort to +effort takes 2 TRANSFER_TIME."""
CT_SETTLING_TIME = 0.5
"""The thesis' CT design: 2 % settling time 0.5 s, damping ratio 1 (section 5.2)."""
HOLD_NATURAL_FREQUENCY = 30.0
"""The HOLD reaction's PD [rad/s], critically damped: KP = 900 1/s^2, KD = 60 1/s. Under a
10 N m load on the WAM's joint 2 it deflects by (M^-1)_22 10 / KP <= 0.02 rad ((M^-1)_22 <=
1.75 1/(kg m^2) over the arm's poses), and it keeps a gain margin of 2 at 1 kHz and 500 Hz with
one sample of latency and a differenced velocity (tests/test_controller_c.py)."""
TRACKING_FRACTION = 0.05
"""Default tracking_max_i: this fraction of joint i's range (0.2 rad on the WAM's joint 2)."""
REFERENCE_MARGIN_FRACTION = 0.02
"""Default reference_margin_i: the reference must stay this fraction of the range inside it."""
JITTER_MAX = 0.25
"""A sample whose spacing differs from Ts by more than this fraction of Ts is late or early."""
SKIP_MAX = 4
"""Most samples one gap may skip (filled in the RC memory) before it is a TIMING fault."""
REPEAT_MAX = 2
"""Most consecutive samples that do not advance the clock (repeated or early) before TIMING."""


@dataclass(frozen=True)
class Field:
    """One member of a C struct: name, C type, element count, description.

    ctype: "real", "int", "int64" (int64_t), "pointer" (real *) or "config" (the config struct);
    count: "" (scalar), "N" (one per joint), "NPARAMS", "NFAULTS" (one per fault code) or
    "NTIMING" (one per timing code)."""

    name: str
    ctype: str
    count: str
    doc: str

    def declaration(self, prefix: str, real: str) -> str:
        """`double ct_kp[WAM7_NDOF];` and the like."""
        ctype = {"real": real, "int": "int", "int64": "int64_t", "pointer": f"{real} *",
                 "config": f"{prefix}_controller_config"}[self.ctype]
        size = f"[{COUNTS[self.count].format(P=prefix.upper())}]" if self.count else ""
        return f"{ctype}{'' if ctype.endswith('*') else ' '}{self.name}{size};"


COUNTS = {"N": "{P}_NDOF", "NPARAMS": "{P}_NPARAMS", "NFAULTS": "{P}_FAULT_COUNT", "NTIMING": "{P}_TIMING_COUNT"}

CONFIG_FIELDS = (
    Field("sample_time", "real", "", "Ts [s]: step is called every Ts; > 0, at most 1e6"),
    Field("ct_kp", "real", "N", "CT KP [1/s^2] (eq. 128); > 0"),
    Field("ct_kd", "real", "N", "CT KD [1/s]; > 0"),
    Field("rc_kp", "real", "N", "RC KP of eq. 140 (u = -KP e - KD e' + Krc y_rc); finite"),
    Field("rc_kd", "real", "N", "RC KD; finite"),
    Field("rc_krc", "real", "N", "RC Krc; finite"),
    Field("rc_cutoff", "real", "", "wc [rad/s] of the RC low-pass filter (eq. 137); > 0"),
    Field("rc_delay", "real", "", "L [s] (eq. 139): D = round(L / Ts) >= 1 (half up)"),
    Field("mode", "int", "N", "CT or RC per joint (the _CT / _RC macros)"),
    Field("anti_windup", "int", "", "1: RC anti-windup rule on; 0: off"),
    Field("effort", "real", "N", "torque saturation [N m]; > 0, _UNLIMITED: none"),
    Field("position_min", "real", "N", "lowest allowed q [rad]; -_UNLIMITED: unchecked"),
    Field("position_max", "real", "N", "highest allowed q, > position_min; _UNLIMITED: unchecked"),
    Field("velocity_max", "real", "N", "largest allowed |qd| and |r'| [rad/s]; > 0, _UNLIMITED: unchecked"),
    Field("tracking_max", "real", "N", "largest allowed |r - q| [rad]; > 0, _UNLIMITED: unchecked"),
    Field("reference_margin", "real", "N",
          "r must lie in [position_min + margin, position_max - margin] [rad]; >= 0, finite, below half the range"),
    Field("reaction", "int", "NFAULTS", "the reaction (_REACTION_*) to each fault, by fault code"),
    Field("hold_kp", "real", "N", "HOLD reaction's KP [1/s^2]; > 0"),
    Field("hold_kd", "real", "N", "HOLD reaction's KD [1/s]; > 0"),
    Field("safe_damping", "real", "", "DAMP reaction's damping [1/s]; finite, >= 0"),
    Field("transfer_time", "real", "", "set_mode's torque ramp [s]: rate bound effort Ts / transfer_time; 0 (abrupt) or >= Ts"),
    Field("jitter_max", "real", "", "late / early beyond this fraction of Ts; in [0, 0.5)"),
    Field("skip_max", "int", "", "most samples one gap may skip before a TIMING fault; >= 0"),
    Field("repeat_max", "int", "", "most consecutive repeated or early samples before a TIMING fault; >= 0"),
)
PARAMETERS_FIELD = Field("p", "real", "NPARAMS", "run-time parameters of the linearisation (copied by init); finite")
STATUS_FIELDS = (
    Field("nu", "real", "N", "the applied law's nu [rad/s^2] (the reaction's under a fault; 0 braking)"),
    Field("saturated", "int", "N", "+1 / -1 where the torque exceeded +effort_i / -effort_i, else 0"),
    Field("rate_limited", "int", "N", "1 where the transfer's rate bound set tau_i"),
    Field("torque_scale", "real", "", "s of the saturation (1: none; see the header)"),
    Field("state", "int", "", "_STATE_RUN, _STATE_FAULT (the sample a fault latched) or _STATE_SAFE"),
    Field("fault", "int", "", "the latched fault (the _FAULT_ codes; 0: none)"),
    Field("fault_joint", "int", "", "its 0-based joint, -1 if none or not per joint"),
    Field("fault_value", "real", "", "the value that tripped it (q_i, qd_i, r_i - q_i, r_i or r'_i; samples for TIMING)"),
    Field("reaction", "int", "", "the reaction running (_REACTION_*; NONE while the law runs)"),
    Field("brake", "int", "", "1: engage the brakes / drop the drives' enable (BRAKE reaction)"),
    Field("timing", "int", "", "this sample's timing code (_TIMING_*)"),
    Field("elapsed", "int", "", "samples the clock advanced (0: repeated or early, 1: on time, n: n - 1 skipped)"),
    Field("timing_counts", "int64", "NTIMING", "samples of each timing code since init"),
)
STATE_FIELDS = (
    Field("config", "config", "", "the validated configuration (mode[] follows set_mode)"),
    Field("delay_line", "pointer", "", "D x NDOF, caller-owned: y_rc of the last D samples"),
    Field("filter_gain", "real", "", "Ts wc"),
    Field("rate", "real", "N", "the transfer's bound [N m per sample], effort Ts / transfer_time"),
    Field("low", "real", "N", "the supervisor's bounds, an unlimited one as the largest finite value: q >= low"),
    Field("high", "real", "N", "q <= high"),
    Field("reference_low", "real", "N", "r >= reference_low"),
    Field("reference_high", "real", "N", "r <= reference_high"),
    Field("speed", "real", "N", "|qd|, |r'| <= speed"),
    Field("tracking", "real", "N", "|r - q| <= tracking"),
    Field("torque", "real", "N", "|tau| <= torque, the saturation"),
    Field("x_rc", "real", "N", "RC filter state (eq. 138)"),
    Field("last_tau", "real", "N", "the torque of the last advancing sample"),
    Field("offset", "real", "N", "the transfer's offset on nu_i [rad/s^2]"),
    Field("decay", "real", "N", "its decay per sample, rate_i / (2 M^_ii(q)) at the switch"),
    Field("last_scale", "real", "", "the torque scale s of the last advancing sample"),
    Field("hold", "real", "N", "the position held by the HOLD reaction"),
    Field("period", "int64", "", "Ts [ns]"),
    Field("tolerance", "int64", "", "jitter_max Ts [ns]"),
    Field("last_time", "int64", "", "timestamp of the last advancing sample [ns]"),
    Field("timing_counts", "int64", "NTIMING", "samples of each timing code since init"),
    Field("delay_samples", "int", "", "D"),
    Field("delay_index", "int", "", "ring-buffer position"),
    Field("pending_mode", "int", "N", "mode requested by set_mode, applied at the next advancing sample"),
    Field("switching", "int", "", "1: some pending_mode differs from config.mode"),
    Field("transfer", "int", "N", "1 while joint i is in its transfer after a switch"),
    Field("transferring", "int", "", "number of joints in transfer"),
    Field("started", "int", "", "1 once a sample was accepted"),
    Field("repeats", "int", "", "consecutive samples that did not advance the clock"),
    Field("state", "int", "", "_STATE_RUN or _STATE_SAFE"),
    Field("fault", "int", "", "latched _FAULT_*"),
    Field("fault_joint", "int", "", "0-based joint of the fault, -1 if none or not per joint"),
    Field("fault_value", "real", "", "the value that tripped the fault"),
    Field("reaction", "int", "", "the running _REACTION_*"),
)
ERRORS = (
    ("OK", "success"),
    ("ENULL", "controller, config or delay_line is NULL (or the controller was never initialised)"),
    ("ESAMPLE_TIME", "sample_time must be finite, positive and at most 1e6 s"),
    ("ECT_GAIN", "ct_kp and ct_kd must be finite and positive (eq. 124)"),
    ("ERC_GAIN", "rc_kp, rc_kd and rc_krc must be finite"),
    ("ECUTOFF", "rc_cutoff must be finite and positive"),
    ("EDELAY", "rc_delay / sample_time must round to 1 .. INT_MAX / NDOF samples"),
    ("EDELAY_LINE", "delay_line_length is below _CONTROLLER_DELAY_LINE_LENGTH(D)"),
    ("EMODE", "mode must be _CT (0) or _RC (1)"),
    ("EANTI_WINDUP", "anti_windup must be 0 or 1"),
    ("EEFFORT", "effort must be positive; NaN means not configured: set it, or _UNLIMITED for no saturation"),
    ("EPOSITION", "position_min must be below position_max; NaN means not configured: set them, or -/+_UNLIMITED"),
    ("EVELOCITY", "velocity_max must be positive; NaN means not configured (the robot file has no velocity): "
                  "set it, or _UNLIMITED"),
    ("ETRACKING", "tracking_max must be positive; NaN means not configured (no joint range to derive it from): "
                  "set it, or _UNLIMITED"),
    ("EREFERENCE_MARGIN", "reference_margin must be finite, >= 0 and below half the joint range; NaN means not "
                          "configured"),
    ("EREACTION", "reaction[fault] must be _REACTION_HOLD, _DAMP or _BRAKE (NONE for FAULT_NONE; "
                  "NONFINITE_SENSOR always BRAKE)"),
    ("EHOLD_GAIN", "hold_kp and hold_kd must be finite and positive"),
    ("ESAFE_DAMPING", "safe_damping must be finite and non-negative"),
    ("ETRANSFER_TIME", "transfer_time must be 0 or finite and at least sample_time"),
    ("ETIMING", "jitter_max must be in [0, 0.5), skip_max and repeat_max >= 0"),
    ("EPARAMETERS", "the run-time parameters p must be finite"),
    ("EJOINT", "joint must be in 0 .. NDOF - 1"),
)
FAULTS = (
    # name, message, default reaction, what fault_value holds
    ("NONE", "no fault: the control law runs", "NONE"),
    ("NONFINITE_SENSOR", "a measured q or qd is not finite", "BRAKE"),
    ("POSITION", "a joint position is outside [position_min, position_max]", "HOLD"),
    ("VELOCITY", "a joint speed exceeds velocity_max", "HOLD"),
    ("TRACKING", "a tracking error |r - q| exceeds tracking_max", "HOLD"),
    ("REFERENCE", "a reference is not finite, r is outside the range less reference_margin, or |r'| > velocity_max",
     "HOLD"),
    ("TIMING", "the clock went back, a gap skipped more than skip_max samples, or more than repeat_max did not "
               "advance", "HOLD"),
    ("NONFINITE_TORQUE", "the control law computed a non-finite torque", "HOLD"),
)
REACTIONS = (
    ("NONE", "the control law runs"),
    ("HOLD", "computed torque around the position at the fault: nu = hold_kp (q_hold - q) - hold_kd qd, "
             "tau = M^ nu + V^ + G^"),
    ("DAMP", "gravity compensation plus damping: tau = M^ (-safe_damping qd) + G^"),
    ("BRAKE", "zero torque and status.brake = 1"),
)
STATES = (
    ("RUN", "the control law runs"),
    ("FAULT", "the sample at which a fault latched (its reaction already acts)"),
    ("SAFE", "the reaction runs, until _controller_reset"),
)
TIMINGS = (
    ("ON_TIME", "one period (within jitter_max Ts) after the last advancing sample"),
    ("FIRST", "the first sample after init"),
    ("LATE", "one period late by more than jitter_max Ts (warning; advances one sample)"),
    ("EARLY", "early by more than jitter_max Ts (warning; within half a period of the last: does not advance)"),
    ("REPEATED", "the same timestamp again (warning; does not advance)"),
    ("SKIPPED", "n > 1 periods after the last (warning; n - 1 samples filled, beyond skip_max a TIMING fault)"),
    ("BACKWARDS", "before the last advancing sample (a TIMING fault)"),
)
PRECISIONS = {
    # C type, literal suffix, math functions, largest finite value
    "double": ("double", "", {"fabs": "fabs", "floor": "floor"}, "DBL_MAX"),
    "float": ("float", "f", {"fabs": "fabsf", "floor": "floorf"}, "FLT_MAX"),
}


def config_fields(runtime_parameters: bool) -> tuple[Field, ...]:
    """The members of NAME_controller_config, in order (p last, run-time-parameter variant only)."""
    return CONFIG_FIELDS + ((PARAMETERS_FIELD,) if runtime_parameters else ())


def hold_gains() -> tuple[float, float]:
    """(KP, KD) of the HOLD reaction: critically damped at HOLD_NATURAL_FREQUENCY."""
    return HOLD_NATURAL_FREQUENCY**2, 2.0 * HOLD_NATURAL_FREQUENCY


@dataclass(frozen=True)
class JointDefaults:
    """One joint's safety defaults and where each comes from (None: not configured, NaN)."""

    effort: float | None
    position: tuple[float, float] | None
    velocity: float | None
    tracking: float | None
    margin: float | None

    @classmethod
    def of(cls, link: Link) -> "JointDefaults":
        span = link.limits[1] - link.limits[0] if link.limits else None

        def derived(fraction: float) -> float | None:  # None where the range gives no positive finite value
            value = None if span is None else fraction * span
            return value if value is not None and 0.0 < value < math.inf else None

        return cls(link.effort, link.limits, link.velocity, derived(TRACKING_FRACTION), derived(REFERENCE_MARGIN_FRACTION))

    def rate(self) -> float | None:
        """The transfer's bound at the default Ts [N m per sample]."""
        return None if self.effort is None else self.effort * SAMPLE_TIME / TRANSFER_TIME


def _literal(value: float | None, suffix: str, missing: str = "NAN") -> str:
    return missing if value is None else c_literal(value) + suffix


def _shown(value: float | None) -> str:
    return "NaN" if value is None else f"{value:.6g}"


def render_controller(prefix: str, model: SymbolicModel, precision: str = "double") -> tuple[str, str]:
    """The header and source text of `model`'s NAME_controller (double or float precision)."""
    robot, runtime_parameters = model.robot, model.runtime_parameters
    real, suffix, math_functions, largest = PRECISIONS[precision]
    kp, kd = gains_from_settling_time(CT_SETTLING_TIME, 1.0)
    hold_kp, hold_kd = hold_gains()
    joints = [JointDefaults.of(link) for link in robot.links]
    joint_defaults = [
        ("effort", [_literal(j.effort, suffix) for j in joints]),
        ("position_min", [_literal(j.position[0] if j.position else None, suffix) for j in joints]),
        ("position_max", [_literal(j.position[1] if j.position else None, suffix) for j in joints]),
        ("velocity_max", [_literal(j.velocity, suffix) for j in joints]),
        ("tracking_max", [_literal(j.tracking, suffix) for j in joints]),
        ("reference_margin", [_literal(j.margin, suffix) for j in joints]),
    ]
    table = [(i + 1, _shown(j.position[0] if j.position else None), _shown(j.position[1] if j.position else None),
              _shown(j.velocity), _shown(j.effort), _shown(j.tracking), _shown(j.margin), _shown(j.rate()))
             for i, j in enumerate(joints)]
    parameters = [c_literal(value) + suffix for value in model.parameter_values]
    standard = PARAMETERS_PER_LINK * robot.ndof
    rows = ([parameters[k:k + PARAMETERS_PER_LINK] for k in range(0, standard, PARAMETERS_PER_LINK)]
            + [parameters[k:k + robot.ndof] for k in range(standard, len(parameters), robot.ndof)])
    defaults = {
        "sample_time": SAMPLE_TIME, "rc_cutoff": THESIS_CUTOFF, "rc_delay": THESIS_DELAY,
        "safe_damping": SAFE_DAMPING, "transfer_time": TRANSFER_TIME, "ct_kp": kp, "ct_kd": kd,
        "rc_kp": THESIS_GAINS.kp, "rc_kd": THESIS_GAINS.kd, "rc_krc": THESIS_GAINS.krc,
        "hold_kp": hold_kp, "hold_kd": hold_kd, "jitter_max": JITTER_MAX,
    }
    P = prefix.upper()

    def named(message: str) -> str:
        return (message.replace("_CONTROLLER_", f"{P}_CONTROLLER_").replace("_UNLIMITED", f"{P}_UNLIMITED")
                .replace("_REACTION_", f"{P}_REACTION_").replace("_CT ", f"{P}_CT ").replace("_RC ", f"{P}_RC "))

    context = dict(
        prefix=prefix,
        P=P,
        version=gen.__version__,
        robot=robot,
        command=regenerate_command(robot, runtime_parameters, precision, model.drives, model.derivation),
        runtime_parameters=runtime_parameters,
        friction="friction" in model.functions,
        real=real,
        suffix=suffix,
        math=math_functions,
        largest=largest,
        config_fields=[dict(declaration=f.declaration(prefix, real), doc=named(f.doc))
                       for f in config_fields(runtime_parameters)],
        status_fields=[dict(declaration=f.declaration(prefix, real), doc=named(f.doc)) for f in STATUS_FIELDS],
        state_fields=[dict(declaration=f.declaration(prefix, real), doc=named(f.doc)) for f in STATE_FIELDS],
        errors=[(name, named(message)) for name, message in ERRORS],
        faults=[(name, message) for name, message, _ in FAULTS],
        default_reactions=[reaction for _, _, reaction in FAULTS],
        reactions=REACTIONS,
        states=STATES,
        timings=TIMINGS,
        joint_defaults=joint_defaults,
        joint_table=table,
        default_parameters=rows,
        defaults={name: c_literal(value) + suffix for name, value in defaults.items()},
        skip_max=SKIP_MAX,
        repeat_max=REPEAT_MAX,
        default_delay_samples=round(THESIS_DELAY / SAMPLE_TIME),
        shown=dict(safe_damping=f"{SAFE_DAMPING:g}", transfer_time=f"{TRANSFER_TIME:g}", hold_kp=f"{hold_kp:g}",
                   hold_kd=f"{hold_kd:g}", hold_frequency=f"{HOLD_NATURAL_FREQUENCY:g}",
                   tracking=f"{TRACKING_FRACTION:g}", margin=f"{REFERENCE_MARGIN_FRACTION:g}",
                   jitter=f"{JITTER_MAX:g}", ct_kp=f"{kp:g}", ct_kd=f"{kd:g}"),
    )
    environment = _environment()
    header = environment.get_template("controller.h.j2").render(context)
    source = environment.get_template("controller.c.j2").render(context)
    return header, source

