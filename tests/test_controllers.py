"""Computed torque (eqs. 119-135) and the sampled repetitive controller (eqs. 136-140)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wamrc.control.computed_torque import ComputedTorque, gains_from_settling_time
from wamrc.control.gains import THESIS_GAINS, RepetitiveGains
from wamrc.control.repetitive import (
    THESIS_CUTOFF,
    THESIS_DELAY,
    JointSwitch,
    RepetitiveController,
    corrected_delay,
    frequency_response,
)


def test_thesis_ct_gains_from_settling_time():
    """Section 5.2: Ts = 0.5 s, xi = 1 -> w_n = 8 rad/s, KP = 64, KD = 16 (eqs. 130-132)."""
    assert gains_from_settling_time(0.5, 1.0) == (64.0, 16.0)
    law = ComputedTorque.from_settling_time()
    assert (law.kp, law.kd) == (64.0, 16.0)


def test_underdamped_and_overdamped_gains():
    kp, kd = gains_from_settling_time(2.0, 0.5)          # eq. 132: w_n = 4 / (xi Ts) = 4
    assert (kp, kd) == pytest.approx((16.0, 4.0), rel=1e-15)
    kp, kd = gains_from_settling_time(1.0, 1.25)         # eq. 134: w_n (1.25 - 0.75) = 4
    assert (kp, kd) == pytest.approx((64.0, 20.0), rel=1e-15)
    # the slow pole of the overdamped error dynamics e'' + KD e' + KP e = 0 sits at -4 / Ts
    assert max(np.roots([1.0, kd, kp]).real) == pytest.approx(-4.0, rel=1e-12)
    with pytest.raises(ValueError, match="settling_time"):
        gains_from_settling_time(0.0, 1.0)


def test_ct_law_eq_128_vectorised():
    law = ComputedTorque(kp=(64.0, 9.0), kd=(16.0, 6.0))
    r, rd, rdd = np.array([1.0, -0.5]), np.array([0.2, 0.0]), np.array([3.0, 1.0])
    q, qd = np.array([0.9, -0.4]), np.array([0.1, 0.3])
    expected = rdd + np.array([16.0, 6.0]) * (rd - qd) + np.array([64.0, 9.0]) * (r - q)
    np.testing.assert_array_equal(law.step(r, rd, rdd, q, qd), expected)
    with pytest.raises(ValueError, match="positive"):
        ComputedTorque(kp=-1.0)


def test_corrected_delay_eq_139():
    assert corrected_delay(1.0, 20 * math.pi) == pytest.approx(0.984137, abs=5e-7)
    assert round(THESIS_DELAY / 1e-3) == round(corrected_delay(1.0, THESIS_CUTOFF) / 1e-3) == 984


def test_rc_sign_convention_and_no_feed_forward():
    """Eq. 140 with the errata's sign: u = 8900 e + 303 e' + 2380 y_rc; r'' is not used."""
    rc = RepetitiveController(THESIS_GAINS, n_joints=1)
    u = rc.step(r=[1.0], rd=[0.5], rdd=[123.0], q=[0.0], qd=[0.0])
    assert u[0] == pytest.approx(8900.0 * 1.0 + 303.0 * 0.5 + 2380.0 * 1.0, rel=1e-15)
    rc.reset()
    assert rc.step([1.0], [0.5], [0.0], [0.0], [0.0])[0] == u[0]


def direct_eq_138(gains: RepetitiveGains, delay_samples: int, wc: float, ts: float,
                  e: np.ndarray, ed: np.ndarray) -> np.ndarray:
    """Forward Euler of eq. 138 with the full histories of x_rc and e (no ring buffer)."""
    steps = e.shape[0]
    x_rc = np.zeros((steps + 1,) + e.shape[1:])
    u = np.zeros_like(e)
    for k in range(steps):
        if k >= delay_samples:
            delayed = x_rc[k - delay_samples] + e[k - delay_samples]
        else:
            delayed = 0.0
        u[k] = -gains.kp * e[k] - gains.kd * ed[k] + gains.krc * (x_rc[k] + e[k])
        x_rc[k + 1] = x_rc[k] + ts * wc * (-x_rc[k] + delayed)
    return u


@pytest.mark.parametrize("delay", [THESIS_DELAY, 0.0117])
def test_ring_buffer_equals_direct_discretisation(delay):
    rng = np.random.default_rng(7)
    steps, joints, ts = 3500, 3, 1e-3
    r, rd = rng.normal(size=(steps, joints)), rng.normal(size=(steps, joints))
    q, qd = rng.normal(size=(steps, joints)), rng.normal(size=(steps, joints))
    gains = RepetitiveGains(kp=-8.9e3, kd=-3.03e2, krc=2.38e3)
    rc = RepetitiveController(gains, joints, delay=delay, cutoff=THESIS_CUTOFF, sample_time=ts)
    ours = np.array([rc.step(r[k], rd[k], 0.0, q[k], qd[k]) for k in range(steps)])
    direct = direct_eq_138(gains, round(delay / ts), THESIS_CUTOFF, ts, r - q, rd - qd)
    np.testing.assert_array_equal(ours, direct)
    rc.reset()
    again = np.array([rc.step(r[k], rd[k], 0.0, q[k], qd[k]) for k in range(steps)])
    np.testing.assert_array_equal(again, ours)


def test_rc_rejects_bad_configuration():
    with pytest.raises(ValueError, match="delay"):
        RepetitiveController(THESIS_GAINS, 1, delay=0.0004)
    with pytest.raises(ValueError, match="n_joints"):
        RepetitiveController(THESIS_GAINS, 0)


def test_joint_switch_selects_per_joint():
    rc, ct = RepetitiveController(THESIS_GAINS, 3), ComputedTorque()
    switch = JointSwitch(rc, ct, mask=[False, True, False])
    args = (np.ones(3), np.zeros(3), np.full(3, 2.0), np.zeros(3), np.zeros(3))
    nu = switch.step(*args)
    reference_rc = RepetitiveController(THESIS_GAINS, 3).step(*args)
    np.testing.assert_array_equal(nu, [ct.step(*args)[0], reference_rc[1], ct.step(*args)[2]])


def test_frequency_responses_of_eqs_136_137_139():
    """Fig. 6: the ideal element has poles on the harmonics; the filter shifts the peaks below
    them; the delay correction of eq. 139 puts the first peak back on 1 / L_Ref."""
    period, cutoff = 1.0, 8 * math.pi
    hertz = np.linspace(0.5, 1.5, 200001)
    omega = 2 * math.pi * hertz
    ideal = frequency_response(2 * math.pi * np.array([0.5, 1.0 + 1e-9]), period)
    assert abs(ideal[1]) > 1e7 and abs(ideal[0]) == pytest.approx(0.5, rel=1e-12)
    filtered = np.abs(frequency_response(omega, period, cutoff))
    corrected = np.abs(frequency_response(omega, corrected_delay(period, cutoff), cutoff))
    assert hertz[filtered.argmax()] < 0.97
    assert hertz[corrected.argmax()] == pytest.approx(1.0, abs=2e-3)
    # near s = 0, eq. 137 behaves as the integrator 1 / (s (L + 1 / wc))
    low = 1e-6
    np.testing.assert_allclose(frequency_response([low], period, cutoff),
                               [1.0 / (1j * low * (period + 1.0 / cutoff))], rtol=1e-5)


def test_repetitive_gains_kbar_round_trip_scaling_and_parts():
    """eq. 144 Kbar = [KP - Krc, KD, Krc] and its inverse (after eq. 167), on the thesis' gains
    worked by hand: Kbar = (-11280, -303, 2380); the PD part (Krc = 0) keeps Kbar1, Kbar2, so
    KP = -11280; the CT stiffness is (11280, 303); scaling multiplies every gain."""
    assert THESIS_GAINS.kbar == (-11280.0, -303.0, 2380.0)
    assert RepetitiveGains.from_kbar((-11280.0, -303.0, 2380.0)) == THESIS_GAINS
    assert THESIS_GAINS.pd_part() == RepetitiveGains(kp=-11280.0, kd=-303.0, krc=0.0)
    assert THESIS_GAINS.stiffness() == (11280.0, 303.0)
    assert THESIS_GAINS.scaled(0.5) == RepetitiveGains(kp=-4450.0, kd=-151.5, krc=1190.0)
    gains = RepetitiveGains(kp=-3.0, kd=-5.0, krc=7.0)
    assert RepetitiveGains.from_kbar(gains.kbar) == gains and gains.scaled(2.0).kbar == (-20.0, -10.0, 14.0)


@pytest.mark.parametrize("kp, kd", [(0.0, 16.0), (64.0, 0.0), (-1.0, 16.0), ((64.0, 0.0), 16.0)])
def test_ct_refuses_a_zero_or_negative_gain(kp, kd):
    """KP, KD > 0 (eq. 124): a zero KP leaves e'' + KD e' = 0, no position feedback at all."""
    with pytest.raises(ValueError, match="KP and KD must be positive"):
        ComputedTorque(kp=kp, kd=kd)
    assert ComputedTorque(kp=1e-9, kd=1e-9).kp == 1e-9


# ---------------------------------------------------------------- the edges, argument by argument

@pytest.mark.parametrize("period, cutoff", [(0.0, 1.0), (-1.0, 1.0), (1.0, 0.0), (1.0, -2.0), (math.nan, 1.0)])
def test_corrected_delay_needs_a_positive_period_and_cutoff(period, cutoff):
    with pytest.raises(ValueError, match=r"^corrected_delay: period and cutoff must be positive, got "
                                         rf"period={period!r}, cutoff={cutoff!r}$"):
        corrected_delay(period, cutoff)


@pytest.mark.parametrize("period, cutoff", [(2.5, 0.5), (0.3, 40.0)])
def test_corrected_delay_puts_the_filtered_phase_at_minus_2_pi(period, cutoff):
    """Eq. 139 for any period and cutoff (a slow filter below 1 rad/s too): at w0 = 2 pi / period
    the delay's phase plus the filter's lag is one full turn, w0 L + atan(w0 / wc) = 2 pi."""
    w0 = 2.0 * math.pi / period
    delay = corrected_delay(period, cutoff)
    assert w0 * delay + math.atan(w0 / cutoff) == pytest.approx(2.0 * math.pi, rel=1e-14)


def test_frequency_response_at_zero_frequency_is_infinite_without_a_warning():
    """The integrating element's pole at s = 0: inf (eq. 136) and no floating-point warning,
    with or without the filter."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for cutoff in (None, 8.0 * math.pi):
            assert not np.isfinite(frequency_response([0.0], 1.0, cutoff)[0])


@pytest.mark.parametrize("kwargs, message", [
    (dict(sample_time=0.0), "sample_time=0.0, cutoff=62.83185307179586"),
    (dict(sample_time=-1e-3), "sample_time=-0.001, cutoff=62.83185307179586"),
    (dict(cutoff=0.0), "sample_time=0.001, cutoff=0.0"),
    (dict(cutoff=-1.0), "sample_time=0.001, cutoff=-1.0"),
])
def test_rc_needs_a_positive_sample_time_and_cutoff(kwargs, message):
    with pytest.raises(ValueError, match=rf"^RepetitiveController: sample_time and cutoff must be positive, "
                                         rf"got {message}$"):
        RepetitiveController(THESIS_GAINS, 1, **kwargs)


def test_rc_configuration_edges():
    """n_joints is named in its error; a cutoff below 1 rad/s and a delay of one sample are
    valid, and the controller keeps its configuration."""
    with pytest.raises(ValueError, match=r"^RepetitiveController: n_joints must be a positive int, got 0$"):
        RepetitiveController(THESIS_GAINS, 0)
    rc = RepetitiveController(THESIS_GAINS, 2, delay=1e-3, cutoff=0.5, sample_time=1e-3)
    assert (rc.delay, rc.cutoff, rc.sample_time, rc.delay_samples, rc.n_joints) == (1e-3, 0.5, 1e-3, 1, 2)
    first = rc.step([1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    # one sample later the filter has seen y_rc[0] = e through the one-sample delay line
    assert rc.x_rc[0] == 0.0
    rc.step([1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    assert rc.x_rc[0] == pytest.approx(1e-3 * 0.5 * 1.0, rel=1e-15)
    assert first[0] == pytest.approx(8900.0 + 2380.0, rel=1e-15)
    rc.reset()  # back to rest, and the one-slot line still steps
    assert rc.step([1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])[0] == first[0]


def test_joint_switch_passes_every_signal_to_both_controllers():
    """With two computed-torque laws (each uses r''), the switch's output is each law's own on
    its joints; a mask that is not one flag per joint is refused, naming its shape."""
    stiff, soft = ComputedTorque(kp=100.0, kd=20.0), ComputedTorque(kp=4.0, kd=4.0)
    switch = JointSwitch(stiff, soft, mask=[1, 0])
    args = (np.array([1.0, 1.0]), np.array([0.5, 0.5]), np.array([3.0, 3.0]), np.zeros(2), np.zeros(2))
    np.testing.assert_array_equal(switch.step(*args), [stiff.step(*args)[0], soft.step(*args)[1]])
    with pytest.raises(ValueError, match=r"^JointSwitch: mask must be one flag per joint, got shape \(2, 2\)$"):
        JointSwitch(stiff, soft, mask=[[True, False], [False, True]])


@pytest.mark.parametrize("damping", [0.0, -0.5])
def test_gains_need_a_positive_damping_ratio(damping):
    with pytest.raises(ValueError, match=rf"^damping_ratio must be positive, got {damping!r}$"):
        gains_from_settling_time(1.0, damping)


def test_overdamped_gains_put_the_slow_pole_at_minus_4_over_ts():
    """Eq. 134 for xi = 3, Ts = 0.7 s: the slow root of s^2 + KD s + KP is -4 / Ts, the damping
    KD / (2 sqrt(KP)) = xi; and from_settling_time hands both gains to the law."""
    kp, kd = gains_from_settling_time(0.7, 3.0)
    assert max(np.roots([1.0, kd, kp]).real) == pytest.approx(-4.0 / 0.7, rel=1e-12)
    assert kd / (2.0 * math.sqrt(kp)) == pytest.approx(3.0, rel=1e-14)
    law = ComputedTorque.from_settling_time(0.7, 3.0)
    assert (law.kp, law.kd) == (kp, kd)


def test_ct_names_the_gains_it_refuses():
    with pytest.raises(ValueError, match=r"^ComputedTorque: KP and KD must be positive \(eq. 124\), got kp=0.0, "
                                         r"kd=16.0$"):
        ComputedTorque(kp=0.0)
