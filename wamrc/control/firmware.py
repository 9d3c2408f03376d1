"""The shipped C controller (generated/NAME/NAME_controller.{h,c}, rendered by gen.emit.controller)
loaded from Python through ctypes: the same library a firmware links, here for the Case 2 closed
loop (wamrc/plant/closed_loop.c calls its step through a function pointer) and for the tests.

    controller = FirmwareController.load("generated/wam7_params")
    config = controller.default_config()            # the C defaults (thesis gains, robot limits)
    config.mode[1] = RC
    controller.init(config)
    tau, status = controller.step(q, qd, r, rd, rdd)  # tau: a reused array; the sample k = 0, 1, ...
    tau, status = controller.step(q, qd, r, rd, rdd, time=k * controller.period)  # or a timestamp [ns]

The library is NAME_controller.c and the folder's dynamics sources (the manifest's `sources`)
compiled together with the strict flags and -ffp-contract=off (no fused multiply-adds), which
makes its torques bit-identical to the Python reference (wamrc.control.computed_torque / repetitive / linearization) on IEEE hardware.
"""

from __future__ import annotations

import ctypes
import json
from pathlib import Path

import numpy as np

from gen.cache import cache_dir
from gen.emit.controller import (ERRORS, FAULTS, REACTIONS, STATE_FIELDS, STATES, STATUS_FIELDS, TIMINGS, Field,
                                 config_fields)
from wamrc.control.computed_torque import ComputedTorque
from wamrc.control.repetitive import RepetitiveController
from wamrc.dynamics.compiled import GENERATED_DIR, build_library

CT, RC = 0, 1
"""Joint modes (NAME_CT, NAME_RC)."""
FAULT_CODES = {name: code for code, (name, *_) in enumerate(FAULTS)}
"""NAME_FAULT_* by name, e.g. FAULT_CODES["POSITION"]."""
REACTION_CODES = {name: code for code, (name, _) in enumerate(REACTIONS)}
"""NAME_REACTION_* by name."""
STATE_CODES = {name: code for code, (name, _) in enumerate(STATES)}
"""NAME_STATE_* by name."""
TIMING_CODES = {name: code for code, (name, _) in enumerate(TIMINGS)}
"""NAME_TIMING_* by name."""
ERROR_CODES = {name: code for code, (name, _) in enumerate(ERRORS)}
"""NAME_CONTROLLER_* return codes of init / set_mode by name."""
FLAGS = ("-O2", "-ffp-contract=off")


class ControllerError(ValueError):
    """NAME_controller_init or _set_mode refused its arguments (the message is the C library's)."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


def _structure(name: str, fields: tuple[Field, ...], ndof: int, nparams: int,
               real: type = ctypes.c_double, config: type | None = None) -> type[ctypes.Structure]:
    """The ctypes mirror of a struct the template declares from the same Field list."""
    scalar = {"real": real, "int": ctypes.c_int, "int64": ctypes.c_int64, "pointer": ctypes.POINTER(real),
              "config": config}
    count = {"N": ndof, "NPARAMS": nparams, "NFAULTS": len(FAULTS), "NTIMING": len(TIMINGS)}
    layout = [(f.name, scalar[f.ctype] * count[f.count] if f.count else scalar[f.ctype]) for f in fields]
    return type(name, (ctypes.Structure,), {"_fields_": layout})


class FirmwareController:
    """One C controller (caller-owned state and delay line, here numpy buffers) of a generated folder."""

    def __init__(self, name: str, ndof: int, runtime_parameters: bool, library_path: Path,
                 precision: str = "double", nparams: int | None = None):
        self.name, self.ndof, self.runtime_parameters = name, ndof, runtime_parameters
        self.precision = precision
        self.library = ctypes.CDLL(str(library_path))
        self.nparams = nparams = (10 * ndof if nparams is None else nparams) if runtime_parameters else 0
        real, self.dtype = (ctypes.c_float, np.float32) if precision == "float" else (ctypes.c_double, np.float64)
        reals = ctypes.POINTER(real)
        self.Config = _structure(f"{name}_controller_config", config_fields(runtime_parameters), ndof, nparams, real)
        self.Status = _structure(f"{name}_controller_status", STATUS_FIELDS, ndof, nparams, real)
        self.State = _structure(f"{name}_controller", STATE_FIELDS, ndof, nparams, real, self.Config)
        self.status = self.Status()
        self.state = self.State()
        self.tau = np.zeros(ndof, dtype=self.dtype)
        self._delay_line = np.zeros(0)
        self._function("init", ctypes.c_int, [ctypes.c_void_p, ctypes.POINTER(self.Config), reals, ctypes.c_size_t])
        self._function("step", ctypes.c_int, [ctypes.c_void_p, ctypes.c_int64] + [reals] * 6
                       + [ctypes.POINTER(self.Status)])
        self._function("set_mode", ctypes.c_int, [ctypes.c_void_p, ctypes.c_int, ctypes.c_int])
        self._function("reset", None, [ctypes.c_void_p])
        self._function("watchdog", ctypes.c_int, [ctypes.c_void_p, ctypes.c_int64, ctypes.c_int])
        self._function("period", ctypes.c_int64, [ctypes.c_void_p])
        self._function("default_config", None, [ctypes.POINTER(self.Config)])
        self._function("delay_samples", ctypes.c_int, [real, real])
        self._function("strerror", ctypes.c_char_p, [ctypes.c_int])
        self._function("fault_string", ctypes.c_char_p, [ctypes.c_int])
        self._inputs = np.zeros((5, ndof), dtype=self.dtype)
        self._pointers = [row.ctypes.data_as(reals) for row in self._inputs] + [self.tau.ctypes.data_as(reals)]
        self._reals = reals
        self._status_pointer = ctypes.byref(self.status)
        self.initialised = False
        self.samples = 0

    @classmethod
    def load(cls, folder: str | Path, build_dir: str | Path | None = None,
             flags: tuple[str, ...] = FLAGS) -> "FirmwareController":
        """Compile (cached, like wamrc.dynamics.compiled) the controller of a generated folder: a
        path, or the name of a folder under the repository's generated/."""
        folder = Path(folder)
        if not folder.is_dir() and len(folder.parts) == 1:
            folder = GENERATED_DIR / folder
        manifest = json.loads((folder / "manifest.json").read_text())
        name = manifest["name"]
        headers = [(folder / f"{name}_{part}.h").read_bytes() for part in ("controller", "dynamics")]
        library = build_library(folder / f"{name}_controller.c", Path(build_dir) if build_dir else cache_dir("compiled"), flags,
                                search=("-I", str(folder)), inputs=headers, also=tuple(folder / file for file in manifest["sources"]))
        return cls(name, manifest["ndof"], manifest["runtime_parameters"], library, manifest.get("precision", "double"),
                   len(manifest.get("parameters", ())) or None)

    def _function(self, suffix: str, restype, argtypes) -> None:
        function = getattr(self.library, f"{self.name}_controller_{suffix}")
        function.restype, function.argtypes = restype, argtypes
        setattr(self, f"_c_{suffix}", function)

    def default_config(self) -> ctypes.Structure:
        """A NAME_controller_config filled by NAME_controller_default_config."""
        config = self.Config()
        self._c_default_config(ctypes.byref(config))
        return config

    def delay_samples(self, sample_time: float, delay: float) -> int:
        """D = round(delay / sample_time) as the C library computes it (0: out of range)."""
        return self._c_delay_samples(sample_time, delay)

    def strerror(self, code: int) -> str:
        """NAME_controller_strerror(code)."""
        return self._c_strerror(code).decode()

    def fault_string(self, fault: int) -> str:
        """NAME_controller_fault_string(fault)."""
        return self._c_fault_string(fault).decode()

    def init(self, config: ctypes.Structure) -> None:
        """NAME_controller_init with a delay line of exactly the size it needs; a refused
        configuration raises ControllerError with the library's message."""
        samples = max(self.delay_samples(config.sample_time, config.rc_delay), 1)
        self._delay_line = np.zeros(samples * self.ndof, dtype=self.dtype)
        self._check(self._c_init(self.address, ctypes.byref(config), self._delay_line.ctypes.data_as(self._reals),
                                 self._delay_line.size))
        self.initialised = True
        self.samples = 0

    def _check(self, code: int) -> None:
        if code != 0:
            raise ControllerError(code, f"{self.name}_controller: {self.strerror(code)}")

    @property
    def address(self) -> int:
        """The address of the C controller state (for C code that steps it)."""
        return ctypes.addressof(self.state)

    @property
    def period(self) -> int:
        """Ts in ns, the unit of the timestamps (NAME_controller_period; 0 before init)."""
        return self._c_period(self.address) if self.initialised else 0

    @property
    def step_address(self) -> int:
        """The C function pointer of NAME_controller_step."""
        return ctypes.cast(self._c_step, ctypes.c_void_p).value

    @property
    def status_address(self) -> int:
        """The address of `status` (the NAME_controller_status the Python calls fill)."""
        return ctypes.addressof(self.status)

    def step(self, q, qd, r, rd, rdd, time: int | None = None) -> tuple[np.ndarray, ctypes.Structure]:
        """One sample taken at `time` [ns] (default: the next period after the last call's, from
        0 after init); returns (tau, status), both reused by the next call (copy to keep them)."""
        self._inputs[0], self._inputs[1], self._inputs[2], self._inputs[3], self._inputs[4] = q, qd, r, rd, rdd
        if time is None:
            time = self.samples * self.period
        self._c_step(self.address, time, *self._pointers, self._status_pointer)
        self.samples = time // self.period + 1
        return self.tau, self.status

    def watchdog(self, now: int, periods: int) -> bool:
        """NAME_controller_watchdog: has the loop not run for more than `periods` periods at `now` [ns]?"""
        return self._c_watchdog(self.address, now, periods) == 1

    def set_mode(self, joint: int, mode: int) -> None:
        """NAME_controller_set_mode: bumpless switch of `joint` (0-based) from the next step."""
        self._check(self._c_set_mode(self.address, joint, mode))

    def reset(self) -> None:
        """NAME_controller_reset."""
        self._c_reset(self.address)


def unsupervised(config: ctypes.Structure) -> ctypes.Structure:
    """`config` with every supervisor limit explicitly unlimited (NAME_UNLIMITED), a margin of 0
    and no saturation: the thesis' simulated loop, which has neither (returns `config`)."""
    for j in range(len(config.effort)):
        config.effort[j] = config.velocity_max[j] = config.tracking_max[j] = np.inf
        config.position_min[j], config.position_max[j] = -np.inf, np.inf
        config.reference_margin[j] = 0.0
    return config


def thesis_config(controller: FirmwareController, computed_torque: ComputedTorque, repetitive: RepetitiveController,
                  repetitive_mask: np.ndarray, parameters: np.ndarray | None = None,
                  supervised: bool = False) -> ctypes.Structure:
    """The configuration that makes the C controller the Python reference's law exactly: the
    gains, Ts, wc and L of `computed_torque` / `repetitive`, RC where `repetitive_mask`, the
    linearisation's parameters p (run-time-parameter variant), and no saturation; no supervisor
    limits (the thesis' loop has none) unless `supervised`, which keeps the robot file's (the
    supervisor must then never act: it changes no torque unless it trips)."""
    config = controller.default_config()
    if controller.delay_samples(repetitive.sample_time, repetitive.delay) != repetitive.delay_samples:
        raise ValueError(f"L / Ts = {repetitive.delay / repetitive.sample_time!r} rounds differently in C "
                         "(half up) and Python (half to even)")
    config.sample_time, config.rc_cutoff, config.rc_delay = repetitive.sample_time, repetitive.cutoff, repetitive.delay
    kp, kd = (np.broadcast_to(np.asarray(gain, dtype=float), (controller.ndof,))
              for gain in (computed_torque.kp, computed_torque.kd))
    mask = np.asarray(repetitive_mask, dtype=bool)
    for j in range(controller.ndof):
        config.ct_kp[j], config.ct_kd[j] = kp[j], kd[j]
        config.rc_kp[j], config.rc_kd[j], config.rc_krc[j] = (repetitive.gains.kp, repetitive.gains.kd,
                                                              repetitive.gains.krc)
        config.mode[j] = RC if mask[j] else CT
        config.effort[j] = np.inf
    if not supervised:
        unsupervised(config)
    if controller.runtime_parameters:
        if parameters is None or np.shape(parameters) != (controller.nparams,):
            raise ValueError(f"parameters: need {controller.nparams} values (10 per link, then any drive parameters)")
        config.p[:] = [float(value) for value in parameters]
    return config
