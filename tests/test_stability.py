"""Independent stability checks (wamrc.design.stability) against closed forms and explicit models."""

from __future__ import annotations

import collections
import math

import numpy as np
import pytest
import scipy.sparse.linalg
import scipy.special

from wamrc.control.gains import THESIS_GAINS, RepetitiveGains
from wamrc.control.repetitive import RepetitiveController
from wamrc.design.stability import (
    Implementation,
    LoopSpec,
    StabilityCheckError,
    _newton_refine,
    _sampled_roots,
    characteristic_function,
    check_gains,
    closed_loop_matrices,
    corrected_delay,
    rightmost_roots,
    sampled_check,
    sampled_spectral_radius,
    sampled_state_matrix,
    sensitivity,
)

THESIS_LOOP = LoopSpec.from_period()

DECOUPLED = RepetitiveGains(kp=-96.0, kd=-20.0, krc=0.0)
"""Krc = 0: det M(s) = (s^2 + 20 s + 96)(s + wc - wc e^{-sL}), exact roots -8 and -12."""


def test_corrected_delay_eq_139():
    """Eq. 139 at L_Ref = 1 s, wc = 20 pi: the filter's phase lag atan(2 pi / wc) = atan(0.1) at
    the fundamental taken off the delay, L = 1 - atan(0.1) / (2 pi) = 0.984137 s."""
    assert corrected_delay(1.0, 20.0 * math.pi) == pytest.approx(1.0 - math.atan(0.1) / (2.0 * math.pi), rel=1e-15)
    assert corrected_delay(1.0, 20.0 * math.pi) == pytest.approx(0.984137, abs=5e-7)
    assert THESIS_LOOP.delay_samples == 984


def test_thesis_gains_rightmost_root_and_sampled_loop():
    report = check_gains(THESIS_GAINS, THESIS_LOOP, required_decay=0.1)
    root = report.rightmost_roots[0]
    assert root.real == pytest.approx(-0.23, abs=0.01)
    assert root.imag == pytest.approx(19.0, abs=0.1)
    assert abs(characteristic_function(root, THESIS_GAINS, THESIS_LOOP)) < 1e-6
    assert report.meets_decay and report.sampled_stable
    assert report.sampled_radius == pytest.approx(0.99977672, abs=1e-8)


def test_rightmost_roots_converge_in_collocation_size():
    _, history = rightmost_roots(THESIS_GAINS, THESIS_LOOP)
    last, previous = np.array(history[-1].rightmost_roots), np.array(history[-2].rightmost_roots)
    assert np.max(np.abs(last - previous)) < 1e-5 * np.max(np.abs(last))


def test_roots_match_lambert_w_when_the_loops_decouple():
    # With Krc = 0 the characteristic function factors into the PD polynomial
    # s^2 + 20 s + 96 = (s + 8)(s + 12) and s + wc - wc e^{-sL}, whose roots are
    # s_k = W_k(wc L e^{wc L}) / L - wc (Lambert W, branches k).
    loop = LoopSpec(wc=20.0, delay=0.5)
    roots, _ = rightmost_roots(DECOUPLED, loop, count=6)
    x = loop.wc * loop.delay
    lambert = [complex(scipy.special.lambertw(x * math.exp(x), k)) / loop.delay - loop.wc
               for k in range(6)]
    expected = sorted((complex(s.real, abs(s.imag)) for s in lambert), key=lambda s: -s.real)
    np.testing.assert_allclose(roots, expected, rtol=0, atol=1e-9)


def test_newton_refinement_accepts_an_exact_root():
    """At s = -8, M(s) = sI - A0 - A1 e^{-sL} is singular (rows 1 and 2 are (-8, -1, 0) and
    (96, 12, 0)): the Newton step det / tr(adj(M) M') is exactly 0 there, where a solve with
    M may raise (it did on SkylakeX kernels) or return garbage."""
    loop = LoopSpec(wc=20.0, delay=0.5)
    a0, a1 = closed_loop_matrices(DECOUPLED, loop)
    singular = -8.0 * np.eye(3) - a0 - a1 * math.exp(8.0 * loop.delay)
    assert np.linalg.matrix_rank(singular) == 2
    assert _newton_refine(complex(-8.0), a0, a1, loop.delay) == -8.0
    assert _newton_refine(complex(-12.3), a0, a1, loop.delay) == pytest.approx(-12.0, abs=1e-13)


def test_newton_refinement_names_its_failure():
    loop = LoopSpec(wc=20.0, delay=0.5)
    a0, a1 = closed_loop_matrices(DECOUPLED, loop)
    with pytest.raises(StabilityCheckError, match="gains: Newton refinement .* did not converge"):
        _newton_refine(complex(-30.0, 3.0), a0, a1, loop.delay, iterations=2)


def _simulate_sampled_loop(gains: RepetitiveGains, loop: LoopSpec, x0: np.ndarray,
                           steps: int) -> np.ndarray:
    """The recursion documented in wamrc.design.stability, stepped literally (r = 0)."""
    ts, wc, d = loop.sample_time, loop.wc, loop.delay_samples
    x1, x2, xrc = x0
    xrc_line = collections.deque([0.0] * d, maxlen=d)  # oldest first: x_rc[k-D] .. x_rc[k-1]
    e_line = collections.deque([0.0] * d, maxlen=d)
    for _ in range(steps):
        e, e_dot = -x1, -x2
        u = -gains.kp * e - gains.kd * e_dot + gains.krc * (xrc + e)
        xrc_next = xrc + ts * wc * (-xrc + xrc_line[0] + e_line[0])
        xrc_line.append(xrc)
        e_line.append(e)
        x1, x2 = x1 + ts * x2 + ts * ts / 2.0 * u, x2 + ts * u
        xrc = xrc_next
    return np.array([x1, x2, xrc])


def test_sampled_state_matrix_is_the_documented_recursion():
    loop = LoopSpec(wc=20.0 * math.pi, delay=0.05)
    x0 = np.array([0.1, -0.2, 0.05])
    state = np.zeros(3 + 2 * loop.delay_samples)
    state[:3] = x0
    matrix = sampled_state_matrix(THESIS_GAINS, loop)
    for _ in range(300):
        state = matrix @ state
    np.testing.assert_allclose(state[:3], _simulate_sampled_loop(THESIS_GAINS, loop, x0, 300),
                               rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("gains", [THESIS_GAINS, RepetitiveGains(kp=-1e5, kd=-3e3, krc=1e3)])
def test_sampled_radius_matches_dense_eigenvalues(gains):
    loop = LoopSpec(wc=20.0 * math.pi, delay=0.1)  # D = 100: 203 states, dense eig is cheap
    dense = np.linalg.eigvals(sampled_state_matrix(gains, loop).toarray())
    radius, dominant = sampled_spectral_radius(gains, loop)
    assert radius == pytest.approx(np.max(np.abs(dense)), rel=1e-10)
    assert np.min(np.abs(dense - dominant)) < 1e-9 or np.min(np.abs(dense - dominant.conjugate())) < 1e-9


def test_sampled_dominant_root_is_an_eigenvalue_of_the_full_loop():
    radius, dominant = sampled_spectral_radius(THESIS_GAINS, THESIS_LOOP)
    matrix = sampled_state_matrix(THESIS_GAINS, THESIS_LOOP).tocsc().astype(complex)
    nearest = scipy.sparse.linalg.eigs(matrix, k=1, sigma=dominant, return_eigenvectors=False)
    assert abs(nearest[0] - dominant) < 1e-9
    assert radius < 1.0


def test_unstable_gains_are_reported_unstable():
    report = check_gains(RepetitiveGains(kp=-1e5, kd=-3e3, krc=1e3), THESIS_LOOP)
    assert not report.sampled_stable and report.sampled_radius > 2.0
    assert report.continuous_stable  # stable in continuous time, unstable at 1 kHz


@pytest.mark.parametrize("field, kwargs", [
    ("wc", dict(wc=0.0, delay=1.0)), ("delay", dict(wc=1.0, delay=-1.0)),
    ("sample_time", dict(wc=1.0, delay=1.0, sample_time=math.nan)),
    ("delay", dict(wc=1.0, delay=1e-4)),
])
def test_bad_loop_inputs_name_the_field(field, kwargs):
    with pytest.raises(StabilityCheckError, match=field):
        LoopSpec(**kwargs)


def test_non_finite_gains_are_rejected():
    with pytest.raises(StabilityCheckError, match="gains.kd"):
        check_gains(RepetitiveGains(kp=-1.0, kd=math.inf, krc=0.0), THESIS_LOOP)


# ---------------------------------------------------------------- the loop as built

LMI_GAINS = RepetitiveGains(kp=-1.298071e4, kd=-5.078766e2, krc=1.138557e5)
"""The guaranteed-cost design at the thesis' settings (README), to 7 digits."""

AS_BUILT = [Implementation.thesis(), Implementation(latency=1, velocity="exact"), Implementation(),
            Implementation(latency=3, velocity="filtered", velocity_cutoff=80.0, sample_time=2e-3)]


def _as_built_id(implementation: Implementation) -> str:
    return f"k{implementation.latency}-{implementation.velocity}-{implementation.sample_time}"


@pytest.mark.parametrize("implementation", AS_BUILT, ids=_as_built_id)
@pytest.mark.parametrize("gains", [THESIS_GAINS, LMI_GAINS], ids=["thesis", "lmi"])
def test_as_built_roots_are_the_dense_eigenvalues(gains, implementation):
    """The roots of the scalar polynomial are the eigenvalues of the explicit state matrix
    (D = 100 or 50: a dense solve is cheap). The matrix's D-fold nilpotent part (the delay
    lines hold 2D states, the loop needs D) comes out of a dense solve as a ring of spurious
    eigenvalues of modulus ~eps^(1/D) ~ 0.7, so the spectra are compared outside |z| = 0.9,
    both ways, and the spectral radius itself."""
    loop = LoopSpec(wc=20.0 * math.pi, delay=0.1)
    dense = np.linalg.eigvals(sampled_state_matrix(gains, loop, implementation).toarray())
    roots = _sampled_roots(gains, loop, implementation)
    outer_dense, outer_roots = dense[np.abs(dense) > 0.9], roots[np.abs(roots) > 0.9]
    assert outer_dense.size == outer_roots.size > 40
    assert max(np.min(np.abs(outer_dense - r)) for r in outer_roots) < 1e-10
    assert max(np.min(np.abs(outer_roots - r)) for r in outer_dense) < 1e-10
    check = sampled_check(gains, loop, implementation)
    assert check.radius == pytest.approx(np.max(np.abs(dense)), rel=1e-12)
    assert check.states == dense.size


class _Estimator:
    """The velocity estimators of Implementation, stepped like wamrc/plant/closed_loop.c."""

    def __init__(self, implementation: Implementation, sample_time: float, q0, qd0):
        self.implementation, self.sample_time = implementation, sample_time
        self.previous, self.value = np.array(q0, dtype=float), np.array(qd0, dtype=float)
        self.gain = implementation.filter_gain(sample_time)

    def __call__(self, q, qd):
        if self.implementation.velocity == "exact":
            return qd
        difference = (q - self.previous) / self.sample_time
        self.value = self.value + self.gain * (difference - self.value)
        self.previous = np.array(q, dtype=float)
        return self.value


@pytest.mark.parametrize("implementation", AS_BUILT, ids=_as_built_id)
def test_as_built_state_matrix_is_the_shipped_controller(implementation):
    """The state matrix steps the loop the shipped controller (wamrc.control.repetitive) makes
    with the estimator and the latency: RepetitiveController fed the estimate, its output
    applied `latency` samples later to the exactly discretised double integrator."""
    loop = implementation.loop(LoopSpec(wc=20.0 * math.pi, delay=0.05))
    ts = loop.sample_time
    x1, x2 = 0.1, -0.2
    controller = RepetitiveController(THESIS_GAINS, 1, loop.delay, loop.wc, ts)
    estimator = _Estimator(implementation, ts, [x1], [x2])
    pending = collections.deque([0.0] * implementation.latency)
    matrix = sampled_state_matrix(THESIS_GAINS, loop, implementation)
    state = np.zeros(matrix.shape[0])
    state[:2] = x1, x2
    if implementation.memory():
        state[3] = x1  # q[k-1] = q[0]: the difference starts at zero
    if implementation.memory() == 2:
        state[4] = x2  # v[-1] = the true velocity
    for _ in range(400):
        v = estimator(np.array([x1]), np.array([x2]))
        u = float(controller.step([0.0], [0.0], [0.0], [x1], v)[0])
        pending.append(u)
        applied = pending.popleft()
        x1, x2 = x1 + ts * x2 + ts * ts / 2.0 * applied, x2 + ts * applied
        state = matrix @ state
        assert state[:2] == pytest.approx([x1, x2], rel=1e-11, abs=1e-14)


def _simulated_growth(gains: list[RepetitiveGains], loop: LoopSpec,
                      implementations: list[Implementation], horizon: float,
                      every: int = 100) -> np.ndarray:
    """Growth rate [1/s] of each channel of a time simulation of the loop as built, the
    recursion of the module doc stepped literally (vectorised over channels, one per
    (gains, implementation)) from a random plant state with the controller at rest: the
    slope of ln |state| fitted over the last two thirds of `horizon`, the state renormalised
    every `every` samples (the loop is linear) so that unstable channels do not overflow."""
    ts, wc, d = loop.sample_time, loop.wc, loop.delay_samples
    kp, kd, krc = (np.array([getattr(g, name) for g in gains]) for name in ("kp", "kd", "krc"))
    latency = np.array([i.latency for i in implementations])
    exact = np.array([i.velocity == "exact" for i in implementations])
    a = np.array([i.filter_gain(ts) for i in implementations])
    channels = np.arange(len(gains))
    x1, x2 = np.random.default_rng(0).standard_normal((2, len(gains)))
    x_rc, line, index = np.zeros(len(gains)), np.zeros((d, len(gains))), 0
    previous, v = x1.copy(), x2.copy()
    outputs, head = np.zeros((latency.max() + 1, len(gains))), 0
    scale, times, logs = np.zeros(len(gains)), [], []
    steps = int(round(horizon / ts))
    for k in range(steps):
        v = np.where(exact, x2, v + a * ((x1 - previous) / ts - v))
        previous = x1
        e = -x1
        y_rc = x_rc + e
        head = (head - 1) % outputs.shape[0]
        outputs[head] = -kp * e + kd * v + krc * y_rc  # u = -KP e - KD e' + Krc y_rc, e' = -v
        delayed = line[index].copy()
        line[index] = y_rc
        index = (index + 1) % d
        x_rc = x_rc + ts * wc * (-x_rc + delayed)
        applied = outputs[(head + latency) % outputs.shape[0], channels]
        x1, x2 = x1 + ts * x2 + ts * ts / 2.0 * applied, x2 + ts * applied
        if (k + 1) % every == 0:
            norm = np.sqrt(x1 ** 2 + x2 ** 2 + x_rc ** 2 + previous ** 2 + v ** 2
                           + (line ** 2).sum(axis=0) + (outputs ** 2).sum(axis=0))
            times.append((k + 1) * ts)
            logs.append(np.log(norm) + scale)
            x1, x2, x_rc, previous, v = x1 / norm, x2 / norm, x_rc / norm, previous / norm, v / norm
            line /= norm
            outputs /= norm
            scale += np.log(norm)
    times, logs = np.array(times), np.array(logs)
    tail = times >= horizon / 3.0
    return np.polyfit(times[tail], logs[tail], 1)[0]


@pytest.mark.parametrize("sample_time", [1e-3, 2e-3])
def test_as_built_growth_rate_matches_a_time_simulation(sample_time):
    """For the thesis' and the LMI gains, latency 0 and 1, exact, differenced and filtered
    velocity: the growth rate ln(radius) / Ts of the slowest mode agrees with the slope of
    ln |state| of a 120 s time simulation of the same loop within 2.5 % (measured: <= 2.1 %, the
    LMI gains with a filtered velocity and no latency at 1 kHz; <= 0.9 % for every other loop),
    stable (-0.22, -1.4 1/s) or not (the LMI gains with latency 1: +0.145 1/s at 1 ms,
    +104 and +141 1/s at 2 ms)."""
    loop = LoopSpec.from_period(sample_time=sample_time)
    cases = [(gains, Implementation(latency=latency, velocity=velocity,
                                    velocity_cutoff=100.0 if velocity == "filtered" else None))
             for gains in (THESIS_GAINS, LMI_GAINS) for latency in (0, 1)
             for velocity in ("exact", "difference", "filtered")]
    simulated = _simulated_growth([g for g, _ in cases], loop, [i for _, i in cases], 120.0)
    for (gains, implementation), rate in zip(cases, simulated):
        predicted = sampled_check(gains, loop, implementation).growth_rate
        assert rate == pytest.approx(predicted, rel=0.025), (gains, implementation)


def test_the_pinned_radii_are_those_of_time_simulations():
    """The spectral radii pinned in test_the_issue_measurements and
    test_thesis_gains_rightmost_root_and_sampled_loop, each recovered independently of the state
    matrix as exp(Ts x the growth rate of a 120 s time simulation of its loop), to the
    simulation's accuracy (a growth rate to 1.5e-3 1/s; measured 1e-3 for the slowest, the thesis loop)."""
    pinned = [(THESIS_GAINS, 1e-3, Implementation.thesis(), 0.99977672, 1e-8),  # value, its last digit
              (LMI_GAINS, 1e-3, Implementation(latency=1, velocity="difference"), 1.000145, 1e-6),
              (LMI_GAINS, 2e-3, Implementation(latency=1, velocity="exact"), 1.2317, 1e-4),
              (THESIS_GAINS, 4e-3, Implementation(latency=1, velocity="exact"), 1.1515, 1e-4)]
    for gains, sample_time, implementation, radius, digit in pinned:
        loop = LoopSpec.from_period(sample_time=sample_time)
        rate = _simulated_growth([gains], loop, [implementation], 120.0)[0]
        tolerance = 1.5e-3 * sample_time + digit / 2.0
        assert math.exp(rate * sample_time) == pytest.approx(radius, abs=tolerance), (radius, rate)


def test_simulated_recursion_is_the_state_matrix():
    """`_simulated_growth`'s literal recursion steps the same loop as the state matrix."""
    loop = LoopSpec(wc=20.0 * math.pi, delay=0.05)
    for implementation in AS_BUILT:
        ts = implementation.loop(loop)
        matrix = sampled_state_matrix(LMI_GAINS, loop, implementation).toarray()
        rate = _simulated_growth([LMI_GAINS], ts, [implementation], 20.0, every=20)[0]
        radius = np.max(np.abs(np.linalg.eigvals(matrix)))
        assert rate == pytest.approx(math.log(radius) / ts.sample_time, rel=0.02)


def test_the_issue_measurements():
    """The measurements that motivated the as-built check (joint 2, thesis settings): the LMI
    gains are unstable at 2 ms with one sample of latency (radius 1.23) and at 1 ms with the
    latency and a differenced velocity (1.00015); the thesis' gains stay stable at 2 ms with
    both and become unstable at 4 ms with the latency (1.15), and their gain margin as built is
    only 1.22 at 500 Hz."""
    def radius(gains, sample_time, velocity, latency=1):
        return sampled_check(gains, THESIS_LOOP, Implementation(
            latency=latency, velocity=velocity, sample_time=sample_time)).radius

    assert radius(LMI_GAINS, 2e-3, "exact") == pytest.approx(1.2317, abs=1e-4)
    assert radius(LMI_GAINS, 1e-3, "difference") == pytest.approx(1.000145, abs=1e-6)
    assert radius(LMI_GAINS, 1e-3, "exact") < 1.0 and radius(LMI_GAINS, 1e-3, "exact", 0) < 1.0
    assert radius(THESIS_GAINS, 2e-3, "difference") < 1.0
    assert radius(THESIS_GAINS, 4e-3, "exact") == pytest.approx(1.1515, abs=1e-4)
    assert radius(THESIS_GAINS, 4e-3, "exact", latency=0) < 1.0
    # the thesis' gains keep a gain margin of only ~1.22 at 500 Hz as built (2.6 at 1 kHz)
    built = {ts: Implementation(sample_time=ts) for ts in (1e-3, 2e-3)}
    assert sampled_check(THESIS_GAINS.scaled(1.20), THESIS_LOOP, built[2e-3]).stable
    assert not sampled_check(THESIS_GAINS.scaled(1.24), THESIS_LOOP, built[2e-3]).stable
    assert sampled_check(THESIS_GAINS.scaled(2.55), THESIS_LOOP, built[1e-3]).stable
    assert not sampled_check(THESIS_GAINS.scaled(2.65), THESIS_LOOP, built[1e-3]).stable


def test_default_check_includes_the_real_loop():
    """check_gains checks the thesis' idealised loop and, by default, a real loop (latency
    1, backward difference) at the loop's sample time; `ok` needs both."""
    report = check_gains(LMI_GAINS, THESIS_LOOP, required_decay=0.1)
    assert report.sampled_stable and report.meets_decay
    (real,) = report.as_built
    assert real.implementation == Implementation() and real.loop.sample_time == 1e-3
    assert not real.stable and not report.ok
    thesis = check_gains(LMI_GAINS, THESIS_LOOP, 0.1, implementations=(Implementation.thesis(),))
    assert thesis.ok and thesis.as_built[0].radius == pytest.approx(thesis.sampled_radius, rel=1e-14)


@pytest.mark.parametrize("implementation", AS_BUILT, ids=_as_built_id)
def test_sensitivity_is_the_closed_loop_response(implementation):
    """S at 1 Hz and 7 Hz against the explicit state matrix: a disturbance acceleration d
    added to the applied u moves x1 by e1^T (zI - A)^-1 b d, b = (Ts^2/2, Ts, 0, ...), and
    S = that over the open-loop n1/dp."""
    loop = LoopSpec(wc=20.0 * math.pi, delay=0.1)
    built = implementation.loop(loop)
    ts = built.sample_time
    matrix = sampled_state_matrix(THESIS_GAINS, loop, implementation).toarray()
    b = np.zeros(matrix.shape[0])
    b[:2] = ts * ts / 2.0, ts
    for frequency in (1.0, 7.0):
        z = np.exp(2j * np.pi * frequency * ts)
        response = np.linalg.solve(z * np.eye(matrix.shape[0]) - matrix, b)[0]
        open_loop = ts * ts / 2.0 * (z + 1.0) / (z - 1.0) ** 2
        expected = response / open_loop
        assert sensitivity(THESIS_GAINS, loop, frequency, implementation) == pytest.approx(
            expected, rel=1e-9)


@pytest.mark.parametrize("kwargs, field", [
    (dict(latency=-1), "latency"), (dict(latency=1.5), "latency"), (dict(latency=True), "latency"),
    (dict(velocity="kalman"), "velocity"), (dict(velocity="filtered"), "velocity_cutoff"),
    (dict(velocity="filtered", velocity_cutoff=-3.0), "velocity_cutoff"),
    (dict(velocity="difference", velocity_cutoff=50.0), "velocity_cutoff"),
    (dict(sample_time=0.0), "sample_time"),
])
def test_bad_implementations_name_the_field(kwargs, field):
    with pytest.raises(StabilityCheckError, match=f"^{field}:"):
        Implementation(**kwargs)
