"""The sampled closed loop of the experiments, in two engines that give the same bits:
`run_closed_loop` (closed_loop.c: the shipped C controller of wamrc.control.firmware and the
MuJoCo steps in one C call per rollout) and `run_python_loop` (a Python controller stepped from
Python, the reference).

What the loop's sensors, clock and actuators do is a `LoopConditions` (arrays realised from an
experiment's imperfections by wamrc.experiments.imperfections; `LoopConditions.ideal` is the
thesis' loop). At controller sample k, with the plant's true q, qd:

    q_m[k]  = res floor(q / res + 0.5) + n_q[k]          (res > 0: encoder quantisation; else q)
    v[0]    = qd[0];  v[k] = v[k-1] + a ((q_m[k] - q_m[k-1]) / Ts - v[k-1])   (k >= 1)
    qd_m[k] = v[k] + n_qd[k]                              (estimate_velocity; else qd + n_qd[k])
    tau_c[k] = controller(q_m[k], qd_m[k], r[k], ...)     (missed[k]: tau_c[k-1], state frozen)
    tau[k]   = tau_c[k - delay]  (0 for k < delay), held for plant_steps[k] plant steps

(v is a first-order low-pass of the finite difference: a = 1 - exp(-wc Ts) is its exact
discretisation for a held input.)
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from wamrc.control.firmware import FirmwareController
from wamrc.control.linearization import FeedbackLinearization
from wamrc.control.repetitive import Controller
from wamrc.plant.native import MJ_STEP, MJCB_TIME, load_library
from wamrc.plant.simulator import Plant, plant_step_function

SOURCE = Path(__file__).with_name("closed_loop.c")
MAX_DOF = 32
"""WAMRC_MAX_DOF of closed_loop.c."""
_DOUBLES = ctypes.POINTER(ctypes.c_double)
_INTS = ctypes.POINTER(ctypes.c_int)
SIGNALS = ("q", "qd", "q_measured", "qd_measured", "nu", "tau", "tau_applied")
"""The K x N outputs of both engines: true q, qd; what the controller saw; its nu and tau_c; the
torque the plant got."""


class DivergedError(RuntimeError):
    """MuJoCo flagged bad accelerations: the rollout diverged (`sample`: the controller sample)."""

    def __init__(self, sample: int, time: float):
        super().__init__(f"MuJoCo reported bad accelerations at controller sample {sample} "
                         f"(t = {time:.3f} s): the rollout diverged")
        self.sample, self.time = sample, time


@dataclass(frozen=True)
class LoopConditions:
    """Sensing, clock and actuation of one rollout (module docstring), K samples of N joints."""

    sample_time: float
    plant_steps: np.ndarray       # K ints
    resolution: np.ndarray        # N, 0 = no quantisation
    position_noise: np.ndarray    # K x N
    velocity_noise: np.ndarray    # K x N
    missed: np.ndarray            # K bools
    velocity_filter: float | None = None  # a; None: the true qd
    actuator_delay: int = 0

    @classmethod
    def ideal(cls, nticks: int, ndof: int, substeps: int, sample_time: float) -> "LoopConditions":
        """The thesis' loop: exact q, qd, every sample on time, torque applied at once."""
        return cls(sample_time, np.full(nticks, substeps, dtype=np.intc), np.zeros(ndof),
                   np.zeros((nticks, ndof)), np.zeros((nticks, ndof)), np.zeros(nticks, dtype=bool))

    @property
    def nticks(self) -> int:
        return len(self.plant_steps)


class _Loop(ctypes.Structure):
    _fields_ = [
        ("ndof", ctypes.c_int), ("nticks", ctypes.c_int), ("plant_steps", _INTS),
        ("r", _DOUBLES), ("rd", _DOUBLES), ("rdd", _DOUBLES),
        ("controller_step", ctypes.c_void_p), ("controller", ctypes.c_void_p),
        ("controller_period", ctypes.c_int64), ("controller_calls", ctypes.c_int64),
        ("status", ctypes.c_void_p), ("status_nu", ctypes.c_void_p), ("single", ctypes.c_int),
        ("plant_step", ctypes.c_void_p), ("step", ctypes.c_void_p), ("timer", ctypes.c_void_p),
        ("resolution", _DOUBLES), ("position_noise", _DOUBLES), ("velocity_noise", _DOUBLES),
        ("estimate_velocity", ctypes.c_int), ("velocity_filter", ctypes.c_double),
        ("sample_time", ctypes.c_double), ("missed", ctypes.POINTER(ctypes.c_ubyte)),
        ("actuator_delay", ctypes.c_int),
        *((name, _DOUBLES) for name in SIGNALS),
        ("fault", _INTS),
    ]


_FIELD_TYPES = dict(_Loop._fields_)


def _doubles(array: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(array, dtype=np.float64)


def run_closed_loop(plant: Plant, controller: FirmwareController, reference: tuple[np.ndarray, np.ndarray, np.ndarray],
                    conditions: LoopConditions) -> dict[str, np.ndarray]:
    """Run the initialised C `controller` for len(reference[0]) samples from the plant's current
    state; returns the K x N SIGNALS and the controller's fault code per sample ("fault").
    Raises DivergedError."""
    if not controller.initialised:
        raise ValueError(f"{controller.name}_controller: init it before running the loop")
    function = load_library(SOURCE, ("-ffp-contract=off",)).wamrc_closed_loop
    function.restype = ctypes.c_int
    function.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.POINTER(_Loop)]
    r, rd, rdd = (_doubles(x) for x in reference)
    nticks, ndof = r.shape
    _check_shapes(conditions, nticks, ndof)
    outputs = {name: np.empty((nticks, ndof)) for name in SIGNALS}
    outputs["fault"] = np.zeros(nticks, dtype=np.intc)
    inputs = dict(plant_steps=np.ascontiguousarray(conditions.plant_steps, dtype=np.intc),
                  resolution=_doubles(conditions.resolution), position_noise=_doubles(conditions.position_noise),
                  velocity_noise=_doubles(conditions.velocity_noise),
                  missed=np.ascontiguousarray(conditions.missed, dtype=np.ubyte))
    pointer = {name: array.ctypes.data_as(_FIELD_TYPES[name])
               for name, array in {**inputs, **outputs, "r": r, "rd": rd, "rdd": rdd}.items()}
    loop = _Loop(
        ndof=ndof, nticks=nticks,
        controller_step=controller.step_address, controller=controller.address,
        controller_period=controller.period, controller_calls=controller.samples,
        status=controller.status_address, status_nu=controller.status_address + type(controller.status).nu.offset,
        single=int(controller.precision == "float"),
        plant_step=ctypes.cast(plant_step_function(), ctypes.c_void_p), step=MJ_STEP, timer=MJCB_TIME,
        estimate_velocity=int(conditions.velocity_filter is not None),
        velocity_filter=conditions.velocity_filter or 0.0, sample_time=conditions.sample_time,
        actuator_delay=conditions.actuator_delay, **pointer,
    )
    failed = function(plant.model._address, plant.data._address, ctypes.byref(loop))
    controller.samples = loop.controller_calls
    if failed < 0:
        raise ValueError(f"closed loop: at most {MAX_DOF} joints, got {ndof}")
    if failed:
        raise DivergedError(failed - 1, float(np.sum(conditions.plant_steps[:failed])) * plant.timestep)
    return outputs


def _check_shapes(conditions: LoopConditions, nticks: int, ndof: int) -> None:
    if conditions.nticks != nticks or conditions.position_noise.shape != (nticks, ndof) \
            or conditions.velocity_noise.shape != (nticks, ndof) or conditions.resolution.shape != (ndof,) \
            or conditions.missed.shape != (nticks,):
        raise ValueError(f"closed loop: conditions for {conditions.nticks} samples do not fit a reference of "
                         f"{nticks} samples x {ndof} joints")
    if ndof > MAX_DOF:
        raise ValueError(f"closed loop: at most {MAX_DOF} joints, got {ndof}")


class Sensor:
    """q_m, qd_m of the module docstring, in numpy (the C loop's `sense` operation for operation)."""

    def __init__(self, conditions: LoopConditions):
        self.conditions = conditions
        self._quantised = conditions.resolution > 0.0
        self._divisor = np.where(self._quantised, conditions.resolution, 1.0)
        self._previous: np.ndarray | None = None
        self._estimate: np.ndarray | None = None

    def measure(self, k: int, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = self.conditions
        position = np.where(self._quantised, c.resolution * np.floor(q / self._divisor + 0.5), q)
        q_m = position + c.position_noise[k]
        velocity = qd
        if c.velocity_filter is not None:
            if k > 0:
                difference = (q_m - self._previous) / c.sample_time
                self._estimate = self._estimate + c.velocity_filter * (difference - self._estimate)
            else:
                self._estimate = qd.copy()
            velocity = self._estimate
        self._previous = q_m
        return q_m, velocity + c.velocity_noise[k]


def run_python_loop(plant: Plant, linearization: FeedbackLinearization, controller: Controller,
                    reference: tuple[np.ndarray, np.ndarray, np.ndarray],
                    conditions: LoopConditions) -> dict[str, np.ndarray]:
    """The reference engine: `controller` (nu = step(r, rd, rdd, q_m, qd_m)) and the linearisation
    in Python around the same plant; the same SIGNALS as `run_closed_loop` (no "fault": the Python
    controllers have no supervisor). Raises DivergedError."""
    r, rd, rdd = reference
    nticks, ndof = r.shape
    _check_shapes(conditions, nticks, ndof)
    signals = {name: np.empty((nticks, ndof)) for name in SIGNALS}
    sensor = Sensor(conditions)
    delay = conditions.actuator_delay
    for k in range(nticks):
        q, qd = plant.q.copy(), plant.qd.copy()
        q_m, qd_m = sensor.measure(k, q, qd)
        if not conditions.missed[k]:
            nu = controller.step(r[k], rd[k], rdd[k], q_m, qd_m)
            tau = linearization.torque(q_m, qd_m, nu)
        elif k > 0:
            nu, tau = signals["nu"][k - 1], signals["tau"][k - 1]
        else:
            nu = tau = np.zeros(ndof)
        signals["q"][k], signals["qd"][k], signals["q_measured"][k], signals["qd_measured"][k] = q, qd, q_m, qd_m
        signals["nu"][k], signals["tau"][k] = nu, tau
        signals["tau_applied"][k] = signals["tau"][k - delay] if k >= delay else 0.0
        plant.step(signals["tau_applied"][k], int(conditions.plant_steps[k]))
        if plant.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            raise DivergedError(k, float(np.sum(conditions.plant_steps[:k + 1])) * plant.timestep)
    return signals
