"""Zero-phase filtering and differentiation of a measurement log, the rows of the sampled-data
model, and the parallel filter and decimation of the identification model (Gautier 1997;
Swevers et al. 1997).

1. The positions q (and the velocities qd, if the log has them) are low-passed with a
   Butterworth filter of ORDER at the cut-off f_c, run forwards and backwards
   (scipy.signal.sosfiltfilt: zero phase, magnitude |H(f)|^2 = 1 / (1 + (f / f_c)^(2 ORDER)),
   Butterworth 1930; Gustafsson 1996 for the forward-backward initial conditions). At the
   excitation's frequencies f the gain is 1 - (f / f_c)^(2 ORDER) to first order: 2e-16 for
   f = f_c / 20 with ORDER = 6 (with 4 the filtered q of a 0.5 Hz motion is 4e-11 rad off, enough
   to move weakly excited base parameters by 1e-6 relative).
2. qd and qdd are Savitzky-Golay derivatives (scipy.signal.savgol_filter(deriv=1, 2); Savitzky
   and Golay 1964): local least-squares polynomials of degree SAVGOL_ORDER over 2M + 1 samples,
   M chosen so that the smoother's own cut-off is SAVGOL_CUTOFF f_c, above the Butterworth
   filter's (Schafer 2011: f_3dB / f_Nyquist ~ (SAVGOL_ORDER + 1) / (3.2 M - 4.6)), so that it
   differentiates what that filter passes without distorting it; with measured qd, qdd is the first
   derivative of the filtered qd.
2b. The rows (TORQUES). A log's torque is either "sampled" (an instantaneous measurement at t_k,
   e.g. a joint torque sensor, or inverse dynamics at the samples: one row per sample, the states
   of steps 1-2) or "held" (default: the command of a digital controller, constant over
   [t_k, t_k + Ts), which is what `collect` logs and what a drive applies). A held torque equals
   the dynamics' torque averaged over its interval, not its value at t_k: taken as instantaneous
   it is half a sample early (a phase error pi f Ts, 1.6e-3 of a 0.5 Hz motion at 1 kHz) and the
   velocity at t_k is not the interval's mean velocity. So each row is the model averaged against
   a kernel whose state averages the samples give exactly (Ts the sample interval):
   the hat h_k of width 2 Ts centred at t_k, from q alone: (tau_k-1 + tau_k) / 2 is its torque,
     (q_k+1 - 2 q_k + q_k-1) / Ts^2 exactly its mean qdd, the difference of the two boxes' mean q
     over Ts its mean qd, (q_k-1 + 10 q_k + q_k+1) / 12 its mean q; then the kernel
     7/6 h_k - 1/12 (h_k-1 + h_k+1) (HAT_TAPS on the hat rows), whose second moment about t_k
     is zero.
   The one approximation left is Yb evaluated at the kernel's mean state rather than averaged
   (Yb is nonlinear in q and qd): an error of the kernel's second moment times the second
   derivative of Yb along the motion, 1.7e-6 of the torque for the WAM at 1 kHz with the hat
   alone, 1.5e-7 with the zero-moment kernel (of the order of Ts^4; tests/test_estimation.py).
   A measured qd is not used with held torques: the box of one interval, which it would allow
   (mean qdd = (qd_k+1 - qd_k) / Ts), has a second moment that no combination of q's kernels
   cancels, and was 30 times less exact. The q of these formulas is the filtered one of step 1
   (every formula is linear, so it commutes with the filter);
3. Parallel filtering: the measured torque and every column of the regressor Yb(q, qd, qdd) go
   through the same zero-phase filter, so tau_f = Yb_f beta holds exactly where tau = Yb beta
   does (a linear filter commutes with the linear model), whatever the filter does to
   the torque's own fast content (Coulomb friction's steps);
4. decimation by D = floor(f_s / (2 f_c)): the filtered signals hold nothing above f_c, so samples
   2 f_c apart carry their information, and the noise left in them is close to white, which the
   least-squares standard deviations assume (Gautier 1997, "parallel filtering and decimation");
5. the first and last ln(1 / TRIM_DECAY) / (2 pi f_c sin(pi / (2 ORDER))) seconds (plus the
   Savitzky-Golay half window) are dropped: there the filters' start-up transients, which decay
   like the slowest pole of the Butterworth filter (real part -2 pi f_c sin(pi / (2 ORDER))), are
   above TRIM_DECAY = 1e-12 of their start (1.7 s at f_c = 10 Hz).

Sources: M. Gautier, "Dynamic identification of robots with power model", Proc. IEEE ICRA 1997;
J. Swevers, C. Ganseman, D. B. Tukel, J. De Schutter and H. Van Brussel, "Optimal robot excitation
and identification", IEEE Trans. Robotics and Automation 13(5), 1997; A. Savitzky and M. J. E.
Golay, "Smoothing and differentiation of data by simplified least squares procedures", Analytical
Chemistry 36(8), 1964; R. W. Schafer, "What is a Savitzky-Golay filter?", IEEE Signal Processing
Magazine 28(4), 2011; F. Gustafsson, "Determining the initial states in forward-backward
filtering", IEEE Trans. Signal Processing 44(4), 1996.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

ORDER = 6  # Butterworth filter order
SAVGOL_ORDER = 6  # degree of the Savitzky-Golay polynomials
SAVGOL_CUTOFF = 3.0  # the Savitzky-Golay smoother's cut-off, in multiples of f_c
TRIM_DECAY = 1e-12  # the filters' transients have decayed by this where the kept samples start
DEFAULT_CUTOFF = 10.0  # Hz
TORQUES = ("held", "sampled")
"""How a log's torque was sampled (step 2b): held over each sample interval, or instantaneous."""
HAT_TAPS = (-1.0 / 12.0, 7.0 / 6.0, -1.0 / 12.0)
"""The hat rows' combination of step 2b: weights summing to 1, second moment about t_k
7/6 Ts^2/6 - 2/12 (Ts^2/6 + Ts^2) = 0."""


@dataclass(frozen=True)
class Filtering:
    """The filter of one log: cut-off [Hz] and sampling rate [Hz], and what follows from them."""

    cutoff: float
    rate: float

    def __post_init__(self) -> None:
        if not 0.0 < self.cutoff <= self.rate / 4.0:
            raise ValueError(f"the cut-off must be positive and at most a quarter of the sampling rate "
                             f"{self.rate:.6g} Hz, got {self.cutoff:.6g} Hz")

    @property
    def sos(self) -> np.ndarray:
        """The Butterworth low-pass in second-order sections."""
        return signal.butter(ORDER, self.cutoff, fs=self.rate, output="sos")

    @property
    def half_window(self) -> int:
        """M of the Savitzky-Golay window 2M + 1 (Schafer 2011), at least SAVGOL_ORDER."""
        normalised = SAVGOL_CUTOFF * self.cutoff / (self.rate / 2.0)
        return max(SAVGOL_ORDER, math.ceil(((SAVGOL_ORDER + 1) / normalised + 4.6) / 3.2))

    @property
    def decimation(self) -> int:
        """D: one sample in D is kept after the parallel filter."""
        return max(1, math.floor(self.rate / (2.0 * self.cutoff)))

    @property
    def trim(self) -> int:
        """Samples dropped at either end."""
        slowest = 2.0 * math.pi * self.cutoff * math.sin(math.pi / (2 * ORDER))  # decay rate of the slowest pole
        return math.ceil(math.log(1.0 / TRIM_DECAY) / slowest * self.rate) + self.half_window

    def kept(self, samples: int) -> np.ndarray:
        """Indices of the samples the estimation uses: trimmed, then every D-th."""
        return np.arange(self.trim, samples - self.trim, self.decimation)

    def minimum_samples(self) -> int:
        """The fewest samples a log needs for forward-backward filtering and the trim."""
        return 2 * self.trim + 1

    def low_pass(self, values: np.ndarray) -> np.ndarray:
        """Zero-phase Butterworth filter along axis 0."""
        return signal.sosfiltfilt(self.sos, values, axis=0)

    def derivative(self, values: np.ndarray, order: int) -> np.ndarray:
        """The `order`-th Savitzky-Golay derivative along axis 0."""
        interval = 1.0 / self.rate
        return signal.savgol_filter(values, 2 * self.half_window + 1, SAVGOL_ORDER, deriv=order, delta=interval,
                                    axis=0)

    def states(self, q: np.ndarray, qd: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) filtered and differentiated (steps 1-2 of the module docstring)."""
        q_f = self.low_pass(q)
        if qd is None:
            return q_f, self.derivative(q_f, 1), self.derivative(q_f, 2)
        qd_f = self.low_pass(qd)
        return q_f, qd_f, self.derivative(qd_f, 1)

    def rows(self, q: np.ndarray, qd: np.ndarray | None, tau: np.ndarray,
             torque: str = "held") -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd, tau) of every row of the model (step 2b), one per sample; the kernels of
        the first and last rows reach past the log and are copies of their neighbours (the trim
        drops them). With held torques a measured qd is not used (step 2b)."""
        if torque == "sampled":
            return (*self.states(q, qd), tau)
        if torque != "held":
            raise ValueError(f"torque: unknown value {torque!r} (expected one of {list(TORQUES)})")
        interval = 1.0 / self.rate
        q_f = self.low_pass(q)
        box = np.empty_like(q_f)  # mean q over [t_k, t_k+1]
        box[1:-2] = (-q_f[:-3] + 13.0 * q_f[1:-2] + 13.0 * q_f[2:-1] - q_f[3:]) / 24.0
        states = [np.empty_like(q_f) for _ in range(3)]  # the hat rows' mean q, qd, qdd
        states[0][1:-1] = (q_f[:-2] + 10.0 * q_f[1:-1] + q_f[2:]) / 12.0
        states[1][2:-2] = np.diff(box[1:-2], axis=0) / interval
        states[2][1:-1] = (q_f[2:] - 2.0 * q_f[1:-1] + q_f[:-2]) / interval ** 2
        for values in states:  # the edge rows (trimmed): copies of the nearest computed one
            values[:2], values[-2:] = values[2], values[-3]
        row_tau = np.empty_like(tau)
        row_tau[1:] = 0.5 * (tau[:-1] + tau[1:])
        row_tau[0] = tau[0]
        states, row_tau = [_taps(values) for values in states], _taps(row_tau)
        return (*states, row_tau)


def _taps(values: np.ndarray) -> np.ndarray:
    """HAT_TAPS along axis 0 (the first and last rows kept)."""
    result = values.copy()
    low, middle, high = HAT_TAPS
    result[1:-1] = low * values[:-2] + middle * values[1:-1] + high * values[2:]
    return result
