"""Repetitive control of the feedback-linearised arm (thesis section 4.5, eqs. 136-140).

The ideal repetitive element H*(s) = 1 / (1 - e^{-sL}) (eq. 136) has poles at every harmonic
k 2 pi / L. To make the loop stabilisable a first-order low-pass filter wc / (s + wc) is put
in series with the delay (eq. 137), which shifts the peaks below the harmonics; the delay
correction of eq. 139,

    L = L_Ref / (2 pi) (2 pi - arctan(2 pi / (wc L_Ref))),

moves the first peak back onto 2 pi / L_Ref (L = 0.984137 s for L_Ref = 1 s, wc = 20 pi;
the thesis rounds to 0.984 s, which gives the same 984-sample delay at 1 ms). Eq. 137 is
realised as (eq. 138)

    x_rc'(t) = wc (-x_rc(t) + x_rc(t - L) + e(t - L)),   y_rc(t) = x_rc(t) + e(t)

and the control law of the linearised joint is (eq. 140, with the errata's sign convention)

    u = -KP e - KD e' + Krc y_rc,   e = r - q, e' = r' - q'

with no r'' feed-forward (Table 1 is reproduced only without it). The thesis' gains
(-8.90e3, -3.03e2, 2.38e3) thus mean u = 8900 e + 303 e' + 2380 y_rc.

Canonical discretisation (`RepetitiveController`, sample time Ts; the sampled stability check
in wamrc.design.stability models exactly this):

    D = round(L / Ts) samples (D >= 1)
    y_rc[k]   = x_rc[k] + e[k]
    u[k]      = -KP e[k] - KD e'[k] + Krc y_rc[k]
    x_rc[k+1] = x_rc[k] + Ts wc (-x_rc[k] + x_rc[k-D] + e[k-D])     (forward Euler of eq. 138)

with x_rc[0] = 0 and x_rc[j] = e[j] = 0 for j < 0 (the controller starts at rest). Since
x_rc[k-D] + e[k-D] = y_rc[k-D], the delay line is one preallocated ring buffer of the last D
values of y_rc per joint: at step k the slot at the read/write index holds y_rc[k-D]; it is
read, then overwritten with y_rc[k], and the index advances modulo D. Every step is the
same fixed sequence of IEEE multiplies and adds (written out in `step`, left to right, with
Ts wc precomputed as one product), so a C port that keeps the operation order and does not
fuse them into FMAs (GCC: -ffp-contract=off, the default under -std=c99) gives bit-identical
results.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wamrc.control.gains import RepetitiveGains

THESIS_CUTOFF = 20.0 * math.pi
"""wc = 10 w_f = 20 pi rad/s (section 5.2)."""

THESIS_DELAY = 0.984
"""L as used in the thesis' simulations [s] (section 5.2; eq. 139 gives 0.984137 s)."""

SAMPLE_TIME = 1e-3
"""The controllers' update period in the thesis, 1 ms (sections 5.4.2 and 5.5.1)."""


def corrected_delay(period: float, cutoff: float) -> float:
    """Eq. 139: the delay L [s] that puts the filtered element's first peak at 2 pi / period."""
    if not period > 0.0 or not cutoff > 0.0:
        raise ValueError(f"corrected_delay: period and cutoff must be positive, "
                         f"got period={period!r}, cutoff={cutoff!r}")
    return period / (2.0 * math.pi) * (2.0 * math.pi - math.atan(2.0 * math.pi / (cutoff * period)))


def frequency_response(omega: ArrayLike, delay: float,
                       cutoff: float | None = None) -> NDArray[np.complex128]:
    """H_rc(j omega) = Y_rc / E: eq. 136 if `cutoff` is None, else eq. 137 (filter wc/(s+wc))."""
    s = 1j * np.asarray(omega, dtype=float)
    delayed = np.exp(-s * delay)
    if cutoff is not None:
        delayed = delayed * cutoff / (s + cutoff)
    with np.errstate(divide="ignore", invalid="ignore"):
        return 1.0 / (1.0 - delayed)


class RepetitiveController:
    """The sampled repetitive controller of eq. 140, vectorised over N joints (see module doc).

    Args:
        gains: KP, KD, Krc (wamrc.control.gains; the same gains on every joint, as in the thesis).
        n_joints: N, the number of channels (joints, or independent simulations).
        delay: L [s] (default the thesis' 0.984 s); D = round(L / sample_time) samples.
        cutoff: wc [rad/s] of the low-pass filter (default 20 pi).
        sample_time: Ts [s] (default 1 ms); call `step` exactly once per sample.

    `step(r, rd, rdd, q, qd)` takes arrays of shape (N,) and returns u = nu (shape (N,)),
    advancing the state by one sample; `rdd` is accepted for interface symmetry with
    `ComputedTorque` and ignored (eq. 140 has no feed-forward). `reset()` returns to rest.
    To run repetitive control on some joints and computed torque on the others, combine two
    controllers with `JointSwitch`.
    """

    def __init__(self, gains: RepetitiveGains, n_joints: int, delay: float = THESIS_DELAY,
                 cutoff: float = THESIS_CUTOFF, sample_time: float = SAMPLE_TIME) -> None:
        if not isinstance(n_joints, int) or n_joints < 1:
            raise ValueError("RepetitiveController: n_joints must be a positive int, "
                             f"got {n_joints!r}")
        if not sample_time > 0.0 or not cutoff > 0.0:
            raise ValueError("RepetitiveController: sample_time and cutoff must be positive, "
                             f"got sample_time={sample_time!r}, cutoff={cutoff!r}")
        samples = round(delay / sample_time)
        if samples < 1:
            raise ValueError(f"RepetitiveController: delay {delay!r} s is shorter than half a "
                             f"sample ({sample_time!r} s)")
        self.gains = gains
        self.delay = delay
        self.cutoff = cutoff
        self.sample_time = sample_time
        self.delay_samples = samples
        self._filter_gain = sample_time * cutoff
        self._x_rc = np.zeros(n_joints)
        self._delay_line = np.zeros((samples, n_joints))
        self._index = 0

    @property
    def n_joints(self) -> int:
        """N, the number of channels."""
        return self._x_rc.shape[0]

    @property
    def x_rc(self) -> NDArray[np.float64]:
        """The filter state x_rc[k] (a copy)."""
        return self._x_rc.copy()

    def reset(self) -> None:
        """Back to rest: x_rc = 0 and an all-zero delay line."""
        self._x_rc[:] = 0.0
        self._delay_line[:] = 0.0
        self._index = 0

    def step(self, r: ArrayLike, rd: ArrayLike, rdd: ArrayLike, q: ArrayLike,
             qd: ArrayLike) -> NDArray[np.float64]:
        """u[k] of eq. 140 for the reference (r, r') and the measured state (q, q')."""
        del rdd
        e = np.asarray(r, dtype=float) - np.asarray(q, dtype=float)
        ed = np.asarray(rd, dtype=float) - np.asarray(qd, dtype=float)
        x_rc = self._x_rc
        y_rc = x_rc + e
        u = -self.gains.kp * e - self.gains.kd * ed + self.gains.krc * y_rc
        delayed = self._delay_line[self._index].copy()
        self._delay_line[self._index] = y_rc
        self._index = (self._index + 1) % self.delay_samples
        self._x_rc = x_rc + self._filter_gain * (-x_rc + delayed)
        return u


class Controller(Protocol):
    """What the experiments drive: nu = step(r, r', r'', q, q') once per sample, and reset()."""

    def step(self, r: ArrayLike, rd: ArrayLike, rdd: ArrayLike, q: ArrayLike,
             qd: ArrayLike) -> NDArray[np.float64]:
        """nu[k] for the reference (r, r', r'') and the measured state (q, q')."""

    def reset(self) -> None:
        """Back to the initial state."""


class JointSwitch:
    """Per-joint choice between two controllers: nu_i from `selected` where mask_i, else `other`.

    Both controllers are stepped every sample (so a stateful one keeps its state consistent);
    each gets the full joint vectors. Example (thesis' trajectory A: RC on joint 2 only):
    JointSwitch(RepetitiveController(THESIS_GAINS, 7), ComputedTorque(), mask=[0,1,0,0,0,0,0]).
    """

    def __init__(self, selected: Controller, other: Controller, mask: ArrayLike) -> None:
        self.mask = np.asarray(mask, dtype=bool)
        if self.mask.ndim != 1:
            raise ValueError("JointSwitch: mask must be one flag per joint, "
                             f"got shape {self.mask.shape}")
        self.selected = selected
        self.other = other

    def step(self, r: ArrayLike, rd: ArrayLike, rdd: ArrayLike, q: ArrayLike,
             qd: ArrayLike) -> NDArray[np.float64]:
        """nu of both controllers, picked per joint by the mask."""
        first = self.selected.step(r, rd, rdd, q, qd)
        second = self.other.step(r, rd, rdd, q, qd)
        return np.where(self.mask, first, second)

    def reset(self) -> None:
        """Reset both controllers."""
        self.selected.reset()
        self.other.reset()
