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
