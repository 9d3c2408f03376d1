"""Stability of the repetitive-control loop for given gains, independent of the LMI design.

Two checks, both computed from the gains alone (no Lyapunov certificate is used):

(a) Continuous time (eqs. 140, 146 with r = 0): the delay equation
        xbar'(t) = (Abar + Bbar Kbar) xbar(t) + Abar_d xbar(t - L)
    is exponentially stable with decay rate alpha = -max Re(s) over the roots of its
    characteristic function  det(s I - Abar - Bbar Kbar - Abar_d e^{-sL}) = 0.  The rightmost
    roots are found as eigenvalues of a Chebyshev-collocation discretisation of the delay
    equation's infinitesimal generator (Breda, Maset, Vermiglio, SIAM J. Sci. Comput. 27(2),
    2005), refined by Newton's method on the characteristic function itself, and the
    discretisation is refined (N -> 2N) until the rightmost roots stop changing.

(b) The sampled loop as built (`Implementation`: sample time Ts, a latency of k samples
    from measurement to torque, a velocity estimator), modelled exactly as
    wamrc.control.repetitive runs the controller:
        D = round(L / Ts) samples,
        x_rc[k+1] = x_rc[k] + Ts wc (-x_rc[k] + x_rc[k-D] + e[k-D])   (forward Euler, eq. 138)
        y_rc[k]   = x_rc[k] + e[k]
        u[k]      = -KP e[k] - KD e'[k] + Krc y_rc[k],   e = r - y = -x1,  e' = -v[k]
    (eq. 140), v[k] being the controller's estimate of x2: the plant's x2 ("exact", the thesis' simulations), the
    backward difference (x1[k] - x1[k-1]) / Ts, or that difference low-passed,
    v[k] = v[k-1] + a (difference - v[k-1]); u[k] is applied from sample k + latency through
    a zero-order hold on the double integrator, discretised exactly:
        x1[k+1] = x1[k] + Ts x2[k] + b Ts^2/2 u[k - latency],   x2[k+1] = x2[k] + b Ts u[k - latency]
    (b the linearised joint's input gain, which the generated derivatives give as 1 to rounding:
    wamrc.control.linearised_joint; n1 and nv below carry it too).
    The thesis' idealised loop is latency 0 with the exact velocity (`Implementation.thesis`);
    a real loop has at least one sample of latency and a differenced velocity (`Implementation()`).
    The loop state is (x1, x2, x_rc), the estimator's memory, u[k-1..k-latency] and the delay
    lines x_rc[k-1..k-D], e[k-1..k-D] (`sampled_state_matrix`). Everything but the delay line
    is one SISO loop, so with the transfer functions of the ZOH plant x1 = n1/dp u,
    n1 = Ts^2/2 (z + 1), dp = (z - 1)^2, and of the estimate v = nv/(dp dv) u (exact:
    nv = Ts (z - 1), dv = 1; filtered: nv = a (z - 1) n1 / Ts, dv = z - (1 - a); difference:
    a = 1), the loop is stable iff every root of the scalar polynomial
        p(z) = z^D c(z) - t(z),   c = (z - 1 + Ts wc) (q(z) + Krc n1 dv),   t = Ts wc q(z),
        q(z) = z^k dp dv - KP n1 dv - KD nv        (k = latency)
    lies inside the unit circle: z^k dp dv (z^D (z - 1 + Ts wc) - Ts wc) (1 + loop gain)
    cleared of denominators. Its degree is D + 3 + k (+ 1 with an estimated velocity), and its roots
    are the non-zero eigenvalues of the loop's state matrix (tests/test_stability.py compares
    them with a dense eigenvalue solve at D = 100 and with time simulations of the controller
    itself). They are found by the Aberth-Ehrlich iteration (~0.1-0.3 s at D = 984, where a
    dense eigenvalue solve of the state or companion matrix takes 5-15 s) and checked against
    Vieta's formula. Quantisation of the measured q is not linear and is not in this check;
    its effect is what the Case 1 runs with a quantised encoder measure (wamrc.experiments.case1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse

from wamrc.control.gains import RepetitiveGains
from wamrc.control.linearised_joint import JointPlant, wam_joint_plant
from wamrc.control.repetitive import corrected_delay

DOUBLE_INTEGRATOR = 1e-9
"""[1/s^2, 1/s]: the largest stiffness and damping of a plant the sampled check accepts."""


MAX_DELAY_SAMPLES = 20_000
"""D = round(L / Ts) at most this (20 s at 1 kHz): the sampled check finds D + 3 roots at O(D^2) a sweep."""
MAX_LATENCY = 1000
"""Samples of latency of a loop as built."""


class StabilityCheckError(ValueError):
    """A stability check got an input it cannot use (names the input and the reason)."""


@dataclass(frozen=True)
class LoopSpec:
    """The repetitive-control loop around one linearised joint (eq. 140).

    wc: cut-off of the RC low-pass filter [rad/s] (eq. 137); delay: L [s] (eq. 139);
    sample_time: Ts of the sampled implementation [s].
    """

    wc: float
    delay: float
    sample_time: float = 1e-3
    plant: JointPlant | None = None
    """The linearised joint (wamrc.control.linearised_joint); None: the WAM's joint 2 from the
    generated derivatives (`wam_joint_plant`, q'' = nu to rounding)."""

    def __post_init__(self) -> None:
        _require_positive("wc", self.wc)
        _require_positive("delay", self.delay)
        _require_positive("sample_time", self.sample_time)
        if not self.delay / self.sample_time <= MAX_DELAY_SAMPLES:
            raise StabilityCheckError(f"delay: L / Ts = {self.delay / self.sample_time:.4g} samples, more than the "
                                      f"{MAX_DELAY_SAMPLES} the sampled check handles")
        if self.delay_samples < 1:
            raise StabilityCheckError(
                f"delay: L = {self.delay} s is shorter than half a sample (Ts = {self.sample_time} s)")

    @classmethod
    def from_period(cls, period: float = 1.0, wc: float = 20.0 * math.pi,
                    sample_time: float = 1e-3) -> "LoopSpec":
        """The loop for a reference of period L_Ref, with L from eq. 139 (thesis: L_Ref = 1 s,
        wc = 10 wf = 20 pi rad/s, giving L = 0.984137 s)."""
        _require_positive("period", period)
        _require_positive("wc", wc)
        return cls(wc=wc, delay=corrected_delay(period, wc), sample_time=sample_time)

    @property
    def delay_samples(self) -> int:
        """D = round(L / Ts)."""
        return int(round(self.delay / self.sample_time))

    def joint_plant(self) -> JointPlant:
        """`plant`, or the WAM's joint 2 linearised through its generated derivatives."""
        return self.plant if self.plant is not None else wam_joint_plant()

    def augmented_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Abar, Abar_d, Bbar) of eq. 146 for the linearised joint x = [q, q'], u = nu, whose
        (A, B) are `joint_plant()`'s (the double integrator of eq. 27, to rounding)."""
        a, b = self.joint_plant().matrices()
        a_bar = np.zeros((3, 3))
        a_bar[:2, :2], a_bar[2, 2] = a, -self.wc
        a_bar_d = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-self.wc, 0.0, self.wc]])
        b_bar = np.vstack([b, [[0.0]]])
        return a_bar, a_bar_d, b_bar

    def input_gain(self) -> float:
        """The plant's gain, for the sampled checks, which discretise a double integrator
        exactly: its stiffness and damping must vanish (to DOUBLE_INTEGRATOR)."""
        plant = self.joint_plant()
        if not (abs(plant.stiffness) <= DOUBLE_INTEGRATOR and abs(plant.damping) <= DOUBLE_INTEGRATOR):
            raise StabilityCheckError(f"plant: {plant} is not a double integrator (stiffness and damping above "
                                      f"{DOUBLE_INTEGRATOR}); the sampled check discretises one exactly")
        return plant.gain


VELOCITY_ESTIMATORS = ("exact", "difference", "filtered")
"""How the controller gets q' (`Implementation.velocity`)."""


@dataclass(frozen=True)
class Implementation:
    """How the sampled loop is built (module doc, check b).

    latency: samples from measurement to torque: the u computed from the sample at k is
    applied from k + latency to k + latency + 1 (0: the thesis' simulations; 1: a real loop,
    where computing and sending the torque, over the WAM's CAN bus for instance, takes one
    period). velocity: "exact" (the plant's q', as in the thesis' simulations), "difference"
    ((q[k] - q[k-1]) / Ts) or "filtered" (that difference through the first-order low-pass
    v[k] = v[k-1] + a ((q[k] - q[k-1]) / Ts - v[k-1]), a = 1 - exp(-2 pi fc Ts), the
    estimator of wamrc/plant/closed_loop.c); velocity_cutoff: its fc [Hz]. sample_time: Ts
    [s], None for the LoopSpec's own (D = round(L / Ts) follows it). The default is a real
    loop, `thesis()` the thesis' idealised one.
    """

    latency: int = 1
    velocity: str = "difference"
    velocity_cutoff: float | None = None
    sample_time: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.latency, bool) or not isinstance(self.latency, int) or not 0 <= self.latency <= MAX_LATENCY:
            raise StabilityCheckError(f"latency: {self.latency!r} must be a whole number of samples from 0 to "
                                      f"{MAX_LATENCY}")
        if self.velocity not in VELOCITY_ESTIMATORS:
            raise StabilityCheckError(
                f"velocity: {self.velocity!r} is not one of {list(VELOCITY_ESTIMATORS)}")
        if self.velocity == "filtered":
            if self.velocity_cutoff is None:
                raise StabilityCheckError("velocity_cutoff: velocity 'filtered' needs the low-pass "
                                          "cut-off [Hz]")
            _require_positive("velocity_cutoff", self.velocity_cutoff)
        elif self.velocity_cutoff is not None:
            raise StabilityCheckError(
                f"velocity_cutoff: {self.velocity_cutoff!r} is only used with velocity = 'filtered'")
        if self.sample_time is not None:
            _require_positive("sample_time", self.sample_time)

    @classmethod
    def thesis(cls) -> "Implementation":
        """The thesis' loop: no latency, the exact velocity."""
        return cls(latency=0, velocity="exact")

    def loop(self, loop: LoopSpec) -> LoopSpec:
        """`loop` at this implementation's sample time (the same wc and L)."""
        if self.sample_time is None or self.sample_time == loop.sample_time:
            return loop
        return LoopSpec(wc=loop.wc, delay=loop.delay, sample_time=self.sample_time, plant=loop.plant)

    def filter_gain(self, sample_time: float) -> float:
        """a of the velocity estimator (1 for the plain difference; unused for "exact")."""
        if self.velocity == "filtered":
            return -math.expm1(-2.0 * math.pi * self.velocity_cutoff * sample_time)
        return 1.0

    def memory(self) -> int:
        """States of the velocity estimator: q[k-1] for a difference, and v[k-1] if filtered."""
        return {"exact": 0, "difference": 1, "filtered": 2}[self.velocity]

    def describe(self) -> str:
        """E.g. "latency 1 sample, backward-difference velocity"."""
        latency = f"latency {self.latency} sample{'s' if self.latency != 1 else ''}"
        velocity = ("exact velocity" if self.velocity == "exact" else "backward-difference velocity"
                    if self.velocity == "difference"
                    else f"difference velocity low-passed at {self.velocity_cutoff:g} Hz")
        rate = "" if self.sample_time is None else f"Ts = {self.sample_time:g} s, "
        return f"{rate}{latency}, {velocity}"


@dataclass(frozen=True)
class SampledCheck:
    """Check (b) of one loop as built: `loop` at the implementation's sample time, the spectral
    radius of its transition matrix and the eigenvalue achieving it (Im >= 0)."""

    implementation: Implementation
    loop: LoopSpec
    radius: float
    dominant: complex

    @property
    def states(self) -> int:
        """Size of the loop's state (`sampled_state_matrix`)."""
        return 3 + 2 * self.loop.delay_samples + self.implementation.memory() + self.implementation.latency

    @property
    def stable(self) -> bool:
        """Every eigenvalue inside the unit circle."""
        return self.radius < 1.0

    @property
    def growth_rate(self) -> float:
        """ln(radius) / Ts [1/s]: the slowest mode grows (> 0) or decays (< 0) as e^(rate t)."""
        return math.log(self.radius) / self.loop.sample_time

    def meets_decay(self, decay: float) -> bool:
        """The slowest mode decays at least at `decay` [1/s] (to 1e-9 relative)."""
        return -self.growth_rate >= decay * (1.0 - 1e-9)


@dataclass(frozen=True)
class RootConvergence:
    """The rightmost roots found with collocation size N (before Newton refinement)."""

    collocation_size: int
    rightmost_roots: tuple[complex, ...]


@dataclass(frozen=True)
class StabilityReport:
    """Outcome of `check_gains`.

    rightmost_roots: the rightmost characteristic roots of the delay equation (one per complex
    pair, Im >= 0, sorted by decreasing real part), Newton-refined; decay_rate = -max Re;
    characteristic_residual: max |det(...)| / scale at those roots; convergence: the rightmost
    roots per collocation size; sampled_radius: spectral radius of the thesis' idealised
    sampled loop (no latency, exact velocity) at loop.sample_time; sampled_dominant: the
    eigenvalue achieving it; as_built: check (b) of each loop as built that was asked for.
    """

    gains: RepetitiveGains
    loop: LoopSpec
    rightmost_roots: tuple[complex, ...]
    decay_rate: float
    characteristic_residual: float
    convergence: tuple[RootConvergence, ...]
    sampled_radius: float
    sampled_dominant: complex
    required_decay: float
    as_built: tuple[SampledCheck, ...] = ()

    @property
    def continuous_stable(self) -> bool:
        """Check (a): every characteristic root in the open left half-plane."""
        return self.decay_rate > 0.0

    @property
    def meets_decay(self) -> bool:
        """decay_rate >= the required beta (to 1e-9 relative, the accuracy of the roots)."""
        return self.decay_rate >= self.required_decay * (1.0 - 1e-9)

    @property
    def sampled_stable(self) -> bool:
        """Check (b): every root of the sampled loop inside the unit circle."""
        return self.sampled_radius < 1.0

    @property
    def as_built_stable(self) -> bool:
        """Check (b) passes for every loop as built in `as_built`."""
        return all(check.stable for check in self.as_built)

    @property
    def ok(self) -> bool:
        """Every check passes and the decay rate reaches the required beta."""
        return (self.continuous_stable and self.meets_decay and self.sampled_stable
                and self.as_built_stable)


# ---------------------------------------------------------------- continuous time (check a)

def closed_loop_matrices(gains: RepetitiveGains, loop: LoopSpec) -> tuple[np.ndarray, np.ndarray]:
    """(A0, A1) = (Abar + Bbar Kbar, Abar_d): xbar' = A0 xbar(t) + A1 xbar(t - L) (eq. 146)."""
    a_bar, a_bar_d, b_bar = loop.augmented_matrices()
    return a_bar + b_bar @ np.array([gains.kbar]), a_bar_d


def characteristic_function(s: complex, gains: RepetitiveGains, loop: LoopSpec) -> complex:
    """det(s I - A0 - A1 e^{-sL})."""
    a0, a1 = closed_loop_matrices(gains, loop)
    return complex(np.linalg.det(s * np.eye(3) - a0 - a1 * np.exp(-s * loop.delay)))


def _chebyshev_differentiation(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Trefethen's cheb(n): points x_j = cos(j pi/n) (x_0 = 1) and the differentiation matrix."""
    x = np.cos(np.pi * np.arange(n + 1) / n)
    c = np.ones(n + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(n + 1)
    dx = x[:, None] - x[None, :]
    d = np.outer(c, 1.0 / c) / (dx + np.eye(n + 1))
    d -= np.diag(d.sum(axis=1))
    return x, d


def generator_matrix(gains: RepetitiveGains, loop: LoopSpec, collocation_size: int) -> np.ndarray:
    """Chebyshev collocation of the delay equation's infinitesimal generator (Breda et al. 2005).

    Abar_d = wc e3 c^T with c = (-1, 0, 1) has rank one: only w = c^T xbar = x_rc - x1 enters
    delayed, as xbar' = A0 xbar + wc e3 w(t - L). The generator therefore acts on
    (xbar(0), w(theta_1..theta_N)), theta_j = L/2 (x_j - 1) (theta_N = -L), w(theta_0 = 0) =
    c^T xbar(0): the first three rows are the delay equation, row j >= 1 is d/dtheta of the
    polynomial collocating w at theta_0..theta_N. Size 3 + N instead of 3(N + 1).
    """
    a0, _ = closed_loop_matrices(gains, loop)
    n = collocation_size
    _, d = _chebyshev_differentiation(n)
    d *= 2.0 / loop.delay
    c = np.array([-1.0, 0.0, 1.0])
    generator = np.zeros((3 + n, 3 + n))
    generator[:3, :3] = a0
    generator[2, -1] = loop.wc
    generator[3:, :3] = np.outer(d[1:, 0], c)
    generator[3:, 3:] = d[1:, 1:]
    return generator


def _determinant_and_adjugate(m: np.ndarray) -> tuple[complex, np.ndarray]:
    """det(M) and adj(M) of a 3 x 3 matrix from the cross products of its rows a_i:
    adj(M) = [a1 x a2, a2 x a0, a0 x a1] (columns), det(M) = a0 . (a1 x a2); no division, so
    a singular M (an exact root) is fine."""
    adjugate = np.column_stack([np.cross(m[1], m[2]), np.cross(m[2], m[0]), np.cross(m[0], m[1])])
    return complex(m[0] @ adjugate[:, 0]), adjugate


def _newton_refine(s: complex, a0: np.ndarray, a1: np.ndarray, delay: float,
                   iterations: int = 50) -> complex:
    """Newton on f(s) = det M(s), M(s) = sI - A0 - A1 e^{-sL}, with f'(s) = tr(adj(M) M')
    (Jacobi's formula), M' = I + L A1 e^{-sL}: no solve with M, so an exact root (f = 0, M
    singular) ends the iteration instead of raising. Stops when the step is at rounding level
    (1e-14 relative) or stops shrinking; StabilityCheckError if f' = 0 (a multiple root) or
    the last step is still above 1e-10 relative."""
    identity = np.eye(3)
    previous = math.inf
    for _ in range(iterations):
        decay = np.exp(-s * delay)
        value, adjugate = _determinant_and_adjugate(s * identity - a0 - a1 * decay)
        if value == 0.0:
            return complex(s)
        derivative = complex(np.trace(adjugate @ (identity + delay * a1 * decay)))
        if derivative == 0.0:
            raise StabilityCheckError(
                f"gains: the characteristic function has a multiple root at {s:.6g} "
                "(det and its derivative vanish); Newton refinement cannot resolve it")
        step = value / derivative
        s = s - step
        scale = max(1.0, abs(s))
        if abs(step) <= 1e-14 * scale or (abs(step) >= previous and abs(step) <= 1e-10 * scale):
            return complex(s)
        previous = abs(step)
    raise StabilityCheckError(
        f"gains: Newton refinement of the characteristic root near {s:.6g} did not converge in "
        f"{iterations} steps (last step {abs(step):.1e})")


def _rightmost(eigenvalues: np.ndarray, count: int) -> tuple[complex, ...]:
    upper = eigenvalues[eigenvalues.imag >= -1e-9 * np.maximum(1.0, np.abs(eigenvalues))]
    order = np.argsort(-upper.real, kind="stable")
    return tuple(complex(upper[i].real, abs(upper[i].imag)) for i in order[:count])


def rightmost_roots(gains: RepetitiveGains, loop: LoopSpec, count: int = 6,
                    start_size: int = 64, max_size: int = 1024, tolerance: float = 1e-5
                    ) -> tuple[tuple[complex, ...], tuple[RootConvergence, ...]]:
    """The `count` rightmost characteristic roots (Im >= 0), Newton-refined.

    The collocation size N doubles from `start_size` until the `count` rightmost generator
    eigenvalues agree with those of the previous size to `tolerance` (relative to max(1, |s|))
    and N >= L max|Im s| (the collocation resolves the oscillation e^{s theta} of those roots
    over [-L, 0]; under-resolved sizes miss high-frequency rightmost roots); the converged
    eigenvalues then seed Newton on the characteristic function, which must move them by less
    than 1e-4 relative. Twice `count` are refined and the `count` rightmost refined roots
    kept, so which roots are reported is decided by the refined (rounding-level) real parts,
    not by the collocation's 1e-5; a root within 1e-9 of the real axis is refined as real,
    and seeds converging to the same root count once.
    """
    a0, a1 = closed_loop_matrices(gains, loop)
    history: list[RootConvergence] = []
    n = start_size
    change = math.inf
    while True:
        try:
            eigenvalues = scipy.linalg.eigvals(generator_matrix(gains, loop, n))
        except np.linalg.LinAlgError as error:
            raise StabilityCheckError(
                f"gains: the eigenvalues of the collocated generator (N = {n}) did not converge "
                f"({error})") from error
        roots = _rightmost(eigenvalues, count)
        history.append(RootConvergence(n, roots))
        if len(history) >= 2:
            previous = np.array(history[-2].rightmost_roots)
            current = np.array(roots)
            change = np.max(np.abs(current - previous) / np.maximum(1.0, np.abs(current)))
            resolved = n >= np.max(np.abs(current.imag)) * loop.delay
            if change <= tolerance and resolved:
                break
        if 2 * n > max_size:
            raise StabilityCheckError(
                f"gains: the rightmost roots did not converge up to collocation size {n} "
                f"(last change {change:.2e})")
        n *= 2
    refined = []
    for root in _rightmost(eigenvalues, 2 * count):
        s = _newton_refine(root, a0, a1, loop.delay)
        if abs(s - root) > 1e-4 * max(1.0, abs(root)):
            raise StabilityCheckError(
                f"gains: Newton moved the collocation root {root:.6g} to {s:.6g}")
        if abs(s.imag) <= 1e-9 * max(1.0, abs(s)):  # a real root: refine it on the real axis
            s = _newton_refine(complex(s.real, 0.0), a0, a1, loop.delay)
        s = complex(s.real, abs(s.imag))
        if all(abs(s - r) > 1e-9 * max(1.0, abs(s)) for r in refined):
            refined.append(s)
    refined.sort(key=lambda r: (-r.real, r.imag))
    return tuple(refined[:count]), tuple(history)


# ---------------------------------------------------------------- sampled loop (check b)

def sampled_state_matrix(gains: RepetitiveGains, loop: LoopSpec,
                         implementation: Implementation | None = None) -> scipy.sparse.csr_matrix:
    """The transition matrix of the sampled loop as built (default the thesis'), state
    (x1, x2, x_rc, estimator memory q[k-1] (and v[k-1]), u[k-1..k-latency],
    x_rc[k-1..k-D], e[k-1..k-D]) — the explicit form of the recursion, for cross-checks."""
    implementation = implementation or Implementation.thesis()
    loop = implementation.loop(loop)
    ts, wc, d = loop.sample_time, loop.wc, loop.delay_samples
    k1, k2, k3 = gains.kbar
    memory, latency = implementation.memory(), implementation.latency
    previous_q, previous_v = 3, 4  # estimator memory (when present)
    u_line = 3 + memory  # u_line + j holds u[k-1-j]
    rc_line = u_line + latency  # rc_line + j holds x_rc[k-1-j]
    e_line = rc_line + d  # e_line + j holds e[k-1-j]
    size = e_line + d
    if implementation.velocity == "exact":
        velocity = {1: 1.0}
    else:
        a = implementation.filter_gain(ts)
        velocity = {0: a / ts, previous_q: -a / ts}
        if memory == 2:
            velocity[previous_v] = 1.0 - a
    control = {0: k1, 2: k3}  # u[k] = Kbar1 x1 + Kbar2 v + Kbar3 x_rc  (e = -x1, e' = -v)
    for column, value in velocity.items():
        control[column] = control.get(column, 0.0) + k2 * value
    applied = control if latency == 0 else {u_line + latency - 1: 1.0}
    entries: dict[tuple[int, int], float] = {}

    def put(row: int, terms: dict[int, float], scale: float = 1.0) -> None:
        for column, value in terms.items():
            entries[(row, column)] = entries.get((row, column), 0.0) + scale * value

    gain = loop.input_gain()
    put(0, {0: 1.0, 1: ts})
    put(0, applied, gain * (ts * ts / 2.0))
    put(1, {1: 1.0})
    put(1, applied, gain * ts)
    put(2, {2: 1.0 - ts * wc, rc_line + d - 1: ts * wc, e_line + d - 1: ts * wc})
    if memory:
        put(previous_q, {0: 1.0})
    if memory == 2:
        put(previous_v, velocity)
    if latency:
        put(u_line, control)
    for j in range(1, latency):
        put(u_line + j, {u_line + j - 1: 1.0})
    put(rc_line, {2: 1.0})
    put(e_line, {0: -1.0})
    for j in range(1, d):
        put(rc_line + j, {rc_line + j - 1: 1.0})
        put(e_line + j, {e_line + j - 1: 1.0})
    rows, cols = zip(*entries)
    return scipy.sparse.csr_matrix((list(entries.values()), (rows, cols)), shape=(size, size))


def _polynomial_factors(gains: RepetitiveGains, loop: LoopSpec, implementation: Implementation
                        ) -> tuple[np.ndarray, np.ndarray, int]:
    """(c, t, D) with p(z) = z^D c(z) - t(z) the characteristic polynomial of the loop as built
    (module doc): c = (z - a) (q(z) + Krc n1 dv), t = Ts wc q(z), q = z^k dp dv - KP n1 dv -
    KD nv, a = 1 - Ts wc; coefficients highest degree first, deg t = deg c - 1."""
    ts, wc, d, gain = loop.sample_time, loop.wc, loop.delay_samples, loop.input_gain()
    pd, plant = _pd_polynomial(gains.kp, gains.kd, ts, implementation, gain)
    c = np.polymul([1.0, ts * wc - 1.0], _add(pd, gains.krc * plant))
    return c, ts * wc * pd, d


def _pd_polynomial(kp: float, kd: float, ts: float, implementation: Implementation,
                   gain: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(q, n1 dv): q(z) = z^k dp dv - KP n1 dv - KD nv of the module doc, the characteristic
    polynomial of the loop without its repetitive element, and the plant's numerator n1 dv
    (`gain` the linearised joint's input gain b, which n1 and nv carry)."""
    n1 = gain * np.array([ts * ts / 2.0, ts * ts / 2.0])
    dp = np.array([1.0, -2.0, 1.0])
    if implementation.velocity == "exact":
        nv, dv = gain * np.array([ts, -ts]), np.array([1.0])
    else:
        a = implementation.filter_gain(ts)
        nv, dv = (a / ts) * np.polymul([1.0, -1.0], n1), np.array([1.0, a - 1.0])
    lag = np.zeros(implementation.latency + 1)
    lag[0] = 1.0
    plant = np.polymul(n1, dv)
    return _add(np.polymul(np.polymul(lag, dp), dv), -_add(kp * plant, kd * nv)), plant


def computed_torque_radius(kp: float, kd: float, sample_time: float,
                           implementation: Implementation | None = None) -> float:
    """Spectral radius of the computed-torque loop as built (eq. 128, nu = r'' + KD e' + KP e on the
    linearised joint; default the thesis' loop): its error loop is the module doc's q(z) with
    the repetitive law's KP = -KP, KD = -KD (the feed-forward r'' is an input, not in the loop),
    degree 3 + latency (+ 1 with an estimated velocity), so its roots come from the companion
    matrix. < 1: stable."""
    implementation = implementation or Implementation.thesis()
    _require_positive("sample_time", sample_time)
    for name, value in (("kp", kp), ("kd", kd)):
        if not math.isfinite(value):
            raise StabilityCheckError(f"gains.{name}: {value} is not finite")
    pd, _ = _pd_polynomial(-kp, -kd, implementation.sample_time or sample_time, implementation)
    return float(np.abs(np.roots(pd)).max())


def _add(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a + b, aligned at the constant term (no trimming of leading zeros)."""
    size = max(a.size, b.size)
    return np.pad(a, (size - a.size, 0)) + np.pad(b, (size - b.size, 0))


def sampled_characteristic_polynomial(gains: RepetitiveGains, loop: LoopSpec,
                                      implementation: Implementation | None = None) -> np.ndarray:
    """Coefficients (highest degree first) of p(z) = z^D c(z) - t(z) (`_polynomial_factors`),
    whose roots are the non-zero eigenvalues of `sampled_state_matrix` (default: the
    thesis' loop, degree D + 3)."""
    implementation = implementation or Implementation.thesis()
    c, t, d = _polynomial_factors(gains, implementation.loop(loop), implementation)
    coefficients = np.zeros(d + c.size)
    coefficients[:c.size] = c
    coefficients[-t.size:] -= t
    return coefficients


def _newton_ratio(z: np.ndarray, d: int, cubic: np.ndarray, tail: np.ndarray,
                  cubic_prime: np.ndarray, tail_prime: np.ndarray) -> np.ndarray:
    """p(z)/p'(z) for p = z^D c - t, divided by z^D outside the unit circle (no overflow)."""
    outside = np.abs(z) >= 1.0
    power = np.where(outside, 1.0 / z, z) ** d  # z^{-D} outside, z^D inside: |power| <= 1
    c, c_prime = np.polyval(cubic, z), np.polyval(cubic_prime, z)
    t, t_prime = np.polyval(tail, z), np.polyval(tail_prime, z)
    value = np.where(outside, c - t * power, power * c - t)
    derivative = np.where(outside, d / z * c + c_prime - t_prime * power,
                          power * (d / z * c + c_prime) - t_prime)
    return value / derivative


def _sampled_roots(gains: RepetitiveGains, loop: LoopSpec,
                   implementation: Implementation | None = None, iterations: int = 500
                   ) -> np.ndarray:
    """All roots of `sampled_characteristic_polynomial`, by the Aberth-Ehrlich simultaneous
    iteration on p(z) = z^D c(z) - t(z) (c of degree 3 + latency + estimator memory).

    A dense companion eigenvalue solve of order D + 3 ~ 1000 costs seconds; this costs
    O(D^2) per sweep and converges cubically. The result is checked against Vieta's formula
    for the sum of the roots and for distinctness, else `StabilityCheckError`.
    """
    implementation = implementation or Implementation.thesis()
    cubic, tail, d = _polynomial_factors(gains, implementation.loop(loop), implementation)
    while tail[-1] == 0.0 and d > 0:  # a root at 0 (t(0) = 0): p = z (z^(D-1) c - t / z)
        tail, d = tail[:-1], d - 1
    degree = d + cubic.size - 1
    cubic_prime, tail_prime = np.polyder(cubic), np.polyder(tail)
    z = _initial_roots(cubic, tail, d, degree)
    active = np.arange(degree)  # roots whose last step was above 1e-14 relative
    for _ in range(iterations):
        moving = z[active]
        ratio = _newton_ratio(moving, d, cubic, tail, cubic_prime, tail_prime)
        inverse = np.subtract.outer(moving, z)  # sum_{j != i} 1 / (z_i - z_j), in place
        inverse[np.arange(active.size), active] = np.inf
        repulsion = np.reciprocal(inverse, out=inverse).sum(axis=1)
        step = ratio / (1.0 - ratio * repulsion)
        z[active] = moving - step
        active = active[np.abs(step) > 1e-14 * np.maximum(np.abs(z[active]), 1e-300)]
        if active.size == 0:
            break
    else:
        raise StabilityCheckError(
            f"gains: the sampled characteristic roots did not converge in {iterations} sweeps")
    vieta = -cubic[1] / cubic[0] if d > 0 else -(cubic[1] - tail[0]) / cubic[0]
    if abs(z.sum() - vieta) > 1e-9 * max(1.0, np.abs(z).sum()):
        raise StabilityCheckError(
            f"gains: sampled roots fail Vieta's check (sum {z.sum():.12g} vs {vieta:.12g})")
    difference = np.abs(z[:, None] - z[None, :]) + np.eye(degree)
    if difference.min() <= 1e-10:
        raise StabilityCheckError("gains: the sampled characteristic roots are not distinct")
    return z


def _initial_roots(cubic: np.ndarray, tail: np.ndarray, d: int, degree: int) -> np.ndarray:
    """Starting points for Aberth-Ehrlich: `degree` angles, each at the modulus r where
    r^D |c(r e^(i theta))| = |t(r e^(i theta))| (a few fixed-point steps from r = 1), which is
    where the bulk of the D roots lies; the few roots near those of c and t are found from there."""
    angles = 2.0 * np.pi * np.arange(degree) / degree + 0.4
    radius = np.ones(degree)
    for _ in range(4):
        z = radius * np.exp(1j * angles)
        ratio = np.abs(np.polyval(tail, z)) / np.maximum(np.abs(np.polyval(cubic, z)), 1e-300)
        radius = np.clip(ratio, 1e-300, 1e300) ** (1.0 / max(d, 1))
        radius = np.clip(radius, 0.5, 2.0)
    return radius * np.exp(1j * angles)


def sampled_check(gains: RepetitiveGains, loop: LoopSpec,
                  implementation: Implementation | None = None) -> SampledCheck:
    """Check (b) of the loop as built (default: the thesis' loop)."""
    implementation = implementation or Implementation.thesis()
    roots = _sampled_roots(gains, loop, implementation)
    dominant = complex(roots[np.argmax(np.abs(roots))])
    return SampledCheck(implementation=implementation, loop=implementation.loop(loop),
                        radius=float(abs(dominant)),
                        dominant=complex(dominant.real, abs(dominant.imag)))


def sensitivity(gains: RepetitiveGains, loop: LoopSpec, frequency: float,
                implementation: Implementation | None = None) -> complex:
    """S = 1 / (1 + loop gain) of the loop as built at `frequency` [Hz], z = e^(j 2 pi f Ts):
    the closed loop's response to a disturbance acceleration d at the plant input relative to
    the open loop's (x1 = n1/dp S d). From the factors of p (module doc):
        S(z) = z^k dp dv (z^D (z - 1 + Ts wc) - Ts wc) / p(z).
    The repetitive element makes |S| small at the harmonics of 1 / L_Ref (eq. 139)."""
    implementation = implementation or Implementation.thesis()
    loop = implementation.loop(loop)
    c, t, d = _polynomial_factors(gains, loop, implementation)
    ts, wc = loop.sample_time, loop.wc
    z = complex(np.exp(2j * np.pi * frequency * ts))
    dv = [1.0] if implementation.velocity == "exact" else [1.0, implementation.filter_gain(ts) - 1.0]
    power = z ** d
    numerator = (z ** implementation.latency * np.polyval([1.0, -2.0, 1.0], z) * np.polyval(dv, z)
                 * (power * (z - 1.0 + ts * wc) - ts * wc))
    return complex(numerator / (power * np.polyval(c, z) - np.polyval(t, z)))


def sampled_spectral_radius(gains: RepetitiveGains, loop: LoopSpec,
                            implementation: Implementation | None = None) -> tuple[float, complex]:
    """Spectral radius of the sampled loop (default the thesis') and the eigenvalue achieving it."""
    check = sampled_check(gains, loop, implementation)
    return check.radius, check.dominant


# ---------------------------------------------------------------- both checks

def check_gains(gains: RepetitiveGains, loop: LoopSpec, required_decay: float = 0.0,
                root_count: int = 6,
                implementations: tuple[Implementation, ...] = (Implementation(),)
                ) -> StabilityReport:
    """Run checks (a) and (b) on `gains` for `loop`: (b) for the thesis' idealised loop at
    loop.sample_time and for every loop as built in `implementations` (default: a real loop,
    one sample of latency and a backward-difference velocity, at loop.sample_time);
    `required_decay` is the beta to compare the decay rate against (meets_decay)."""
    for name in ("kp", "kd", "krc"):
        value = getattr(gains, name)
        if not math.isfinite(value):
            raise StabilityCheckError(f"gains.{name}: {value} is not finite")
    if not math.isfinite(required_decay) or required_decay < 0.0:
        raise StabilityCheckError(f"required_decay: {required_decay} must be finite and >= 0")
    roots, history = rightmost_roots(gains, loop, count=root_count)
    a0, a1 = closed_loop_matrices(gains, loop)
    scale = max(1.0, float(np.abs(a0).max() + np.abs(a1).max())) ** 3
    residual = max(abs(characteristic_function(s, gains, loop)) for s in roots) / scale
    radius, dominant = sampled_spectral_radius(gains, loop)
    return StabilityReport(
        gains=gains, loop=loop, rightmost_roots=roots, decay_rate=-roots[0].real,
        characteristic_residual=residual, convergence=history, sampled_radius=radius,
        sampled_dominant=dominant, required_decay=required_decay,
        as_built=tuple(sampled_check(gains, loop, i) for i in implementations))


def _require_positive(name: str, value: float) -> None:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0.0:
        raise StabilityCheckError(f"{name}: {value!r} must be a finite number > 0")
