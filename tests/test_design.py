"""LMI gain design (wamrc.design.lmi): derivation, well-posedness, guarantees, errors, CLI."""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import math

import numpy as np
import pytest

from wamrc.control.gains import THESIS_GAINS, RepetitiveGains
from wamrc.design import cli as design_cli
from wamrc.design.lmi import (
    MARGIN,
    MARGIN_TOLERANCE,
    REAL_LOOPS,
    DesignError,
    DesignSpec,
    certify_gains,
    cost_curvature,
    design_gains,
    lmi_blocks,
    reduced_lmi,
)
from wamrc.design.stability import (
    Implementation,
    LoopSpec,
    StabilityCheckError,
    sampled_check,
    sensitivity,
)


@pytest.fixture(scope="module")
def thesis_design():
    return design_gains(DesignSpec())


def _relative(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / np.abs(b)))


def test_lmi_is_the_decay_rate_condition_of_eq_153():
    """Eq. 166 as implemented is the congruence (eqs. 161-165) of the condition derived from
    first principles: along eq. 152, Xi' + (eta^T Gamma eta + u^T Theta u)/lambda is the
    quadratic form of Phi (eq. 157 with He{P(A + BK + beta I)}). Fails on the eq. 160
    misprint (2 beta I) and on the eq. 163 one (+S)."""
    rng = np.random.default_rng(7)
    loop = LoopSpec.from_period()
    a_bar, a_bar_d, b_bar = loop.augmented_matrices()
    beta, lam = 0.37, 2.5
    e, f = np.diag([0.3, 1.1, 10.0]), np.array([[1e-2]])
    m = rng.standard_normal((3, 3))
    p = m @ m.T + np.eye(3)
    m = rng.standard_normal((3, 3))
    q = m @ m.T + 0.5 * np.eye(3)
    k = rng.standard_normal((1, 3)) * 10.0
    growth = math.exp(beta * loop.delay)
    for _ in range(5):
        eta, eta_delayed = rng.standard_normal(3), rng.standard_normal(3)
        eta_dot = (a_bar + b_bar @ k + beta * np.eye(3)) @ eta + growth * a_bar_d @ eta_delayed
        u = k @ eta
        derivative = (2.0 * eta_dot @ p @ eta + eta @ q @ eta - eta_delayed @ q @ eta_delayed
                      + (eta @ e.T @ e @ eta + u @ f.T @ f @ u) / lam)
        # eq. 166 at W = P^-1, S = W Q W, Y = K W, undone by Psi^-1 = diag(P, P, 1, I), then the
        # Schur complement of the -lambda blocks (eqs. 158-160):
        w = np.linalg.inv(p)
        lmi = lmi_blocks(a_bar, a_bar_d, b_bar, e, f, beta, loop.delay, w, w @ q @ w, k @ w, lam)
        psi_inv = np.zeros((10, 10))
        psi_inv[:3, :3] = p
        psi_inv[3:6, 3:6] = p
        psi_inv[6:, 6:] = np.eye(4)
        phi_full = psi_inv @ lmi @ psi_inv
        upper, coupling, lower = phi_full[:6, :6], phi_full[:6, 6:], phi_full[6:, 6:]
        phi = upper - coupling @ np.linalg.solve(lower, coupling.T)
        z = np.concatenate([eta, eta_delayed])
        assert z @ phi @ z == pytest.approx(derivative, rel=1e-10)


def test_design_certificate_margins(thesis_design):
    """Eq. 166 itself (full S) holds with its margin; the reported matrices are consistent."""
    c = thesis_design.certificate
    assert c.lmi_max_eigenvalue <= -0.4 * MARGIN  # S = W c c^T W / mu + (MARGIN / 2) I
    assert c.w_min_eigenvalue > 0.0 and c.s_min_eigenvalue == MARGIN / 2.0
    np.testing.assert_allclose(c.P @ c.W, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(c.Q, c.P @ c.S @ c.P, rtol=1e-12)
    kbar = np.linalg.solve(c.W, c.Y.ravel())  # Kbar = Y W^-1 (cond W = 7.8e5 in xbar)
    np.testing.assert_allclose(thesis_design.gains.kbar, kbar, rtol=1e-9)
    assert c.cost_bound == pytest.approx(np.trace(c.P), rel=1e-12)


def test_refined_optimum_is_on_the_boundary_of_the_solved_lmi(thesis_design):
    """The refined point (W, Y, nu) satisfies the LMI the conic solver was given — reduced
    eq. 166 <= -MARGIN I in the scaled coordinates — to rounding, with equality (an optimum
    lies on the boundary), and trace(P) is stationary in nu."""
    spec, c = thesis_design.spec, thesis_design.certificate
    loop = spec.loop
    scaling = np.diag([1.0, loop.wc, 1.0])
    inverse = np.linalg.inv(scaling)
    a_bar, _, b_bar = loop.augmented_matrices()
    lmi = np.block(reduced_lmi(
        inverse @ a_bar @ scaling, inverse @ b_bar, scaling.T @ np.array([[-1.0], [0.0], [1.0]]),
        np.array([[0.0], [0.0], [1.0]]), np.diag(spec.state_weight) @ scaling,
        np.array([[spec.input_weight]]), spec.beta, loop.delay, loop.wc,
        inverse @ c.W @ inverse.T, c.Y @ inverse.T, c.multiplier))
    rounding = 1e-13 * np.abs(lmi).max()
    assert np.linalg.eigvalsh((lmi + lmi.T) / 2.0).max() == pytest.approx(-MARGIN, abs=rounding)
    assert abs(c.slope) <= 1e-12


def test_design_minimises_the_certified_cost(thesis_design):
    """Every neighbouring gain certifies more (`certify_gains`, itself refined to the exact
    fixed-gain optimum), by x^T H x / 2 with H = `cost_curvature` (H > 0: a strict minimum),
    in each coordinate and along each principal direction, even at 1e-3 relative in the flat
    valley; the thesis' gains certify a bound 17 times larger."""
    ours = thesis_design.certificate.cost_bound
    assert certify_gains(thesis_design.gains).cost_bound == pytest.approx(ours, rel=1e-12)
    hessian = cost_curvature(thesis_design)
    curvature, directions = np.linalg.eigh(hessian)
    np.testing.assert_allclose(curvature, [0.179, 1.866, 9.577], rtol=2e-3)  # checked by the neighbours below
    kbar = np.array(thesis_design.gains.kbar)
    for x in [*(1e-3 * np.eye(3)), *(1e-3 * directions.T)]:
        for sign in (-1.0, 1.0):
            neighbour = certify_gains(RepetitiveGains.from_kbar(kbar * (1.0 + sign * x)))
            assert neighbour.cost_bound - ours == pytest.approx(x @ hessian @ x / 2.0, rel=0.05)
    thesis = certify_gains(THESIS_GAINS)  # feasible (a certificate exists) but not optimal
    assert thesis.lmi_max_eigenvalue < 0.0
    assert thesis.cost_bound > 10.0 * ours


COST_TOLERANCE = 1e3
"""A conic solver stopped at relative tolerance tol (Design.tolerance) is asked for gains whose
exact certified trace(P) is within COST_TOLERANCE tol of the optimum (measured: Clarabel 39 tol,
SCS 0.06 tol)."""


@pytest.mark.parametrize("solver", ["CLARABEL", "SCS"])
def test_conic_solvers_agree_to_what_the_flat_valley_determines(solver, thesis_design):
    """Each conic solver's own optimum, before refinement (Clarabel, interior point; SCS,
    first-order ADMM at eps 1e-9, ~7 s: the independent second solver): the exact certified
    trace(P) of its gains is within COST_TOLERANCE tol of the optimum, so its gains are within
    sqrt(2 COST_TOLERANCE tol trace(P) / lambda_min(H)) of the optimal ones (x^T H x >=
    lambda_min |x|^2): the agreement the flat valley allows, 1.6e-3 for Clarabel (measured
    1.1e-4), 5e-3 for SCS (measured 1.8e-5). The trace(P) a solver reports for its own point is
    not below the optimum by more than that tolerance (else it would claim a cost no gains
    reach); above the optimum it is only as accurate as the solver's stopping rule (SCS's
    residuals are relative to the data's norms, which reach 1e5 here: its report was 3e-6 above
    the optimum with SCS 3.4.0, 1e-6 with 3.3.2, on the same machine), which is why the
    certified cost of its gains, exact and independent of the solver's last iterates, is the
    check. Refined from either seed, the optimum is the same to rounding."""
    design = thesis_design if solver == "CLARABEL" else design_gains(DesignSpec(solver=solver))
    assert design.status == "optimal" and design.solver == solver
    optimum = thesis_design.certificate.cost_bound
    tolerance = COST_TOLERANCE * design.tolerance * optimum
    assert design.solver_cost_bound >= optimum - tolerance
    certified = certify_gains(RepetitiveGains.from_kbar(design.solver_kbar)).cost_bound
    assert 0.0 <= certified - optimum <= tolerance
    flattest = np.linalg.eigvalsh(cost_curvature(thesis_design))[0]
    assert _relative(design.solver_kbar, thesis_design.gains.kbar) <= math.sqrt(
        2.0 * tolerance / flattest)
    assert _relative(design.certificate.kbar, thesis_design.certificate.kbar) < 1e-12
    assert design.certificate.cost_bound == pytest.approx(optimum, rel=1e-12)


def _perturbed(values, scale: float, rng: np.random.Generator):
    """Each value times 1 + s u, |u| in [0.5, 1] with a random sign: rounding-level noise."""
    return tuple(float(v) * (1.0 + scale * rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 1.0))
                 for v in values)


def _printed(arguments: argparse.Namespace) -> tuple[int, str]:
    """Exit code and the printed result of `python -m wamrc design`, without its last line
    (total time, and the conic solver's tolerance tier and time: not results)."""
    stream = io.StringIO()
    with contextlib.redirect_stdout(stream):
        code = design_cli.main(arguments)
    lines = stream.getvalue().rstrip("\n").split("\n")
    assert lines[-1].startswith("(")
    return code, "\n".join(lines[:-1])


@pytest.fixture(scope="module")
def printed_references() -> dict[str, tuple[argparse.Namespace, tuple[int, str]]]:
    parser = argparse.ArgumentParser()
    design_cli.configure(parser)
    return {mode: (parser.parse_args(argv), _printed(parser.parse_args(argv)))
            for mode, argv in (("design", []), ("gains", ["--gains=-8.90e3,-3.03e2,2.38e3"]),
                               ("as-built", ["--method", "as-built"]))}


@pytest.mark.parametrize("seed, scale", [(0, 1e-15), (1, 1e-14), (2, 1e-13), (3, 1e-13),
                                         (4, 1e-13)])
def test_printed_results_are_independent_of_rounding(seed, scale, printed_references):
    """The proof that the results do not depend on the machine: every input of the design
    (wc, L_Ref -> L, Ts, beta, E, F; for the as-built method also the gain margin) and of the
    root finder and sampled-loop checks (the gains, wc, L, Ts, the sample times of the loops
    as built) perturbed at rounding level prints exactly the same gains, status, certificate,
    input weight, verdicts, rightmost roots, spectral radii, growth rates and sensitivities
    (module doc of wamrc.design.lmi)."""
    rng = np.random.default_rng(seed)
    for mode, (arguments, reference) in printed_references.items():
        perturbed = copy.copy(arguments)
        perturbed.wc, perturbed.period, perturbed.sample_time = _perturbed(
            (arguments.wc, arguments.period, arguments.sample_time), scale, rng)
        perturbed.as_built_sample_times = _perturbed(arguments.as_built_sample_times, scale, rng)
        if mode in ("design", "as-built"):
            perturbed.beta, perturbed.input_weight, perturbed.gain_margin = _perturbed(
                (arguments.beta, arguments.input_weight, arguments.gain_margin), scale, rng)
            perturbed.state_weight = _perturbed(arguments.state_weight, scale, rng)
        else:
            perturbed.gains = _perturbed(arguments.gains, scale, rng)
        assert _printed(perturbed) == reference, mode


@pytest.mark.parametrize("beta", [0.1, 2.0])
def test_decay_rate_guarantee_holds_on_the_delay_equation(beta, thesis_design):
    design = thesis_design if beta == 0.1 else design_gains(DesignSpec(beta=beta))
    report = design.stability  # wamrc.design.stability.check_gains on the designed gains
    assert report.gains == design.gains and report.required_decay == beta
    assert -report.rightmost_roots[0].real >= beta
    assert report.sampled_radius < 1.0


def test_continuous_certificate_unstable_at_1khz_is_rejected():
    # beta = 3: the LMI gives Krc ~ 6e6, decay >= 3 in continuous time, spectral radius ~ 5.8.
    with pytest.raises(DesignError, match="sample_time: .* unstable"):
        design_gains(DesignSpec(beta=3.0))


def test_beta_beyond_the_true_decay_rate_is_infeasible():
    """The thesis' gains decay at 0.226 1/s (rightmost root), so no certificate can exist for
    beta = 1 (a valid eq. 166 at beta implies decay >= beta)."""
    with pytest.raises(DesignError, match="beta: the LMI of eq. 166 with Kbar fixed .* infeasible"):
        certify_gains(THESIS_GAINS, DesignSpec(beta=1.0))


@pytest.mark.parametrize("kwargs, field", [
    (dict(beta=math.nan), "beta"), (dict(beta=-1.0), "beta"), (dict(beta=20.0), "beta"),
    (dict(input_weight=0.0), "input_weight"), (dict(state_weight=(0.0, math.inf, 1.0)), "state_weight"),
    (dict(solver="MOSEK"), "solver"),
])
def test_bad_design_inputs_name_the_field(kwargs, field):
    with pytest.raises(DesignError, match=field):
        DesignSpec(**kwargs)


@pytest.mark.parametrize("kwargs, field", [(dict(wc=0.0), "wc"), (dict(period=-1.0), "period"),
                                           (dict(wc=math.inf), "wc")])
def test_bad_loop_inputs_name_the_field(kwargs, field):
    with pytest.raises(StabilityCheckError, match=field):
        LoopSpec.from_period(**kwargs)


def _run_cli(argv, capsys):
    parser = argparse.ArgumentParser()
    design_cli.configure(parser)
    code = design_cli.main(parser.parse_args(argv))
    return code, capsys.readouterr()


def test_cli_checks_given_gains(capsys):
    code, out = _run_cli(["--gains=-8.90e3,-3.03e2,2.38e3"], capsys)
    assert code == 0
    assert "KP = -8.900000e+03" in out.out
    assert "-0.225950 +- 18.965193j" in out.out
    assert "spectral radius 0.99977" in out.out


def test_cli_reports_design_errors(capsys):
    code, out = _run_cli(["--beta", "20"], capsys)
    assert code == 2 and "error: beta:" in out.err


@pytest.mark.parametrize("argv, message", [
    (["--beta", "-1"], "beta: -1.0 must be a finite number >= 0"),
    (["--wc", "-1"], "wc: -1.0 must be a finite number > 0"),
    (["--period", "0"], "period: 0.0 must be a finite number > 0"),
    (["--input-weight", "0"], "input_weight: 0.0 must be a finite number > 0"),
    (["--latency", "-1"], "latency: -1 must be a whole number of samples from 0 to 1000"),
    (["--velocity", "filtered"], "velocity_cutoff: velocity 'filtered' needs the low-pass cut-off [Hz]"),
    (["--gain-margin", "0.5", "--method", "as-built"], "gain_margin: 0.5 must be a finite number >= 1"),
])
def test_cli_bad_inputs_are_one_line_errors(argv, message, capsys):
    code, out = _run_cli(argv, capsys)
    assert code == 2 and out.err == f"python -m wamrc design: error: {message}\n"


@pytest.mark.parametrize("option", ["--state-weight", "--gains"])
@pytest.mark.parametrize("value", ["1,2", "1,nan,3", "a,b,c"])
def test_cli_rejects_malformed_triples(option, value):
    parser = argparse.ArgumentParser()
    design_cli.configure(parser)
    with pytest.raises(SystemExit):
        parser.parse_args([f"{option}={value}"])


# ---------------------------------------------------------------- the loop as built

@pytest.fixture(scope="module")
def as_built_design():
    return design_gains(DesignSpec.as_built())


def test_guaranteed_cost_gains_are_rejected_in_the_loop_as_built():
    """At the thesis' settings the guaranteed-cost gains are stable in the thesis' idealised
    loop but not with one sample of latency and a differenced velocity at 1 kHz: required,
    that loop rejects them, naming it."""
    with pytest.raises(DesignError, match=(
            r"^implementations: the guaranteed-cost gains \(KP, KD, Krc\) = \(-1.298071e\+04, "
            r".* are unstable in the loop as built with Ts = 0.001 s, latency 1 sample, "
            r"backward-difference velocity \(spectral radius 1.00014544")):
        design_gains(DesignSpec(implementations=REAL_LOOPS))


def test_as_built_design_is_certified_in_the_loops_as_built(as_built_design):
    """The as-built design at the thesis' settings: its gains decay at beta in continuous
    time (the delay equation) and in the thesis' sampled loop, and in each loop as built
    (1 kHz and 500 Hz, one sample of latency, backward difference) they decay at beta and stay
    stable with the loop gain doubled, the 500 Hz margin being the active one."""
    design = as_built_design
    report = design.stability
    assert design.spec.method == "as-built" and design.spec.implementations == REAL_LOOPS
    assert report.ok and report.meets_decay and report.sampled_stable
    assert [c.loop.sample_time for c in report.as_built] == [1e-3, 2e-3]
    for check, margin in zip(report.as_built, design.margins):
        assert check.stable and check.meets_decay(design.spec.beta)
        assert margin.growth_rate <= MARGIN_TOLERANCE
        again = sampled_check(design.gains.scaled(2.0), design.spec.loop, check.implementation)
        assert again.radius == pytest.approx(margin.radius, rel=1e-14)
    assert design.margins[1].radius == pytest.approx(1.0, abs=1e-12)  # active: 500 Hz, x 2
    assert design.certificate.lmi_max_eigenvalue < 0.0  # eq. 166 holds at its F


def test_as_built_weight_is_the_least_that_keeps_the_margins(as_built_design):
    """The as-built gains are the guaranteed-cost optimum at the chosen input weight F (so
    eq. 166 certifies them), and at a slightly smaller F the 500 Hz loop with the gains
    doubled is unstable: F is the least weight (locally) that keeps the margin."""
    spec = as_built_design.spec
    same = design_gains(DesignSpec(input_weight=spec.input_weight))
    assert _relative(same.gains.kbar, as_built_design.gains.kbar) < 1e-12
    smaller = design_gains(DesignSpec(input_weight=spec.input_weight * (1.0 - 1e-6)))
    doubled = sampled_check(smaller.gains.scaled(2.0), spec.loop, REAL_LOOPS[1])
    assert not doubled.stable
    assert spec.input_weight == pytest.approx(2.06e-3, rel=5e-3)  # the value the bracket above pins down


def test_as_built_design_keeps_the_thesis_rejection(as_built_design):
    """|S| at the task frequency 1 Hz and its harmonics 2-5 Hz, in the idealised loop and in
    each loop as built, is at most the thesis' gains' (measured: -90.7 dB against -82.3 dB at
    1 Hz)."""
    loop = as_built_design.spec.loop
    for implementation in (Implementation.thesis(), *REAL_LOOPS):
        for frequency in (1.0, 2.0, 3.0, 4.0, 5.0):
            ours = abs(sensitivity(as_built_design.gains, loop, frequency, implementation))
            thesis = abs(sensitivity(THESIS_GAINS, loop, frequency, implementation))
            assert ours < thesis, (implementation, frequency)


def test_cli_reports_idealised_and_as_built_loops(capsys):
    """--gains: both verdicts and radii side by side; a loop as built that fails makes the
    exit status 1 (the LMI gains at 1 kHz with latency and a differenced velocity)."""
    code, out = _run_cli(["--gains=-1.298071e4,-5.078766e2,1.138557e5"], capsys)
    assert code == 1
    lines = out.out.splitlines()
    idealised = next(line for line in lines if line.lstrip().startswith("idealised (thesis)"))
    assert "0.998558313" in idealised and idealised.rstrip().endswith("stable")
    built = [line for line in lines if line.lstrip().startswith("as built  ")]
    assert len(built) == 2 and all(line.rstrip().endswith("UNSTABLE") for line in built)
    assert "1.000145439" in built[0] and "1.326292" in built[1]


def test_cli_require_as_built_rejects_the_guaranteed_cost_design(capsys):
    code, out = _run_cli(["--require-as-built"], capsys)
    assert code == 2
    assert out.err.startswith("python -m wamrc design: error: implementations: the guaranteed-cost")
    assert out.err.count("\n") == 1


@pytest.mark.parametrize("kwargs, field", [
    (dict(method="robust"), "method"), (dict(method="as-built"), "implementations"),
    (dict(implementations=(Implementation(sample_time=5.0),)), "implementations"),
    (dict(implementations=[Implementation()]), "implementations"),
    (dict(gain_margin=0.5), "gain_margin"), (dict(gain_margin=math.nan), "gain_margin"),
])
def test_bad_as_built_inputs_name_the_field(kwargs, field):
    with pytest.raises(DesignError, match=f"^{field}:"):
        DesignSpec(**kwargs)
