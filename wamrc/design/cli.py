"""`python -m wamrc design`: the LMI gains of the repetitive controller (or given gains) and
their independent stability checks (wamrc.design, wamrc.design.stability), for the thesis'
idealised sampled loop and, side by side, for the loops as built (--latency, --velocity,
--as-built-sample-times; default one sample of latency and a backward-difference velocity at
1 kHz and 500 Hz).

Exit status: 0 if the design succeeded (its required checks: decay rate, the idealised loop
and, with --method as-built or --require-as-built, the loops as built) or, with --gains, if
every printed check passes; 1 if a check of given gains fails; 2 for a bad input or a
rejected design."""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from wamrc.cli import comma_separated
from wamrc.control.gains import RepetitiveGains
from wamrc.control.repetitive import SAMPLE_TIME, THESIS_CUTOFF
from wamrc.design.lmi import (
    METHODS,
    REAL_LOOPS,
    SOLVER_SETTINGS,
    Design,
    DesignError,
    DesignSpec,
    check_gains,
    cost_curvature,
    design_gains,
)
from wamrc.design.stability import (
    VELOCITY_ESTIMATORS,
    Implementation,
    LoopSpec,
    SampledCheck,
    StabilityCheckError,
    StabilityReport,
    sampled_check,
    sensitivity,
)
from wamrc.trajectories import THESIS_PERIOD


STATIONARY_SLOPE = 1e-9
"""|d trace(P)/d nu| printed as 0: the refined optimum's slope is ~1e-16."""

AS_BUILT_SAMPLE_TIMES = tuple(loop.sample_time for loop in REAL_LOOPS)
"""The loops as built are checked at 1 kHz and 500 Hz (lmi.REAL_LOOPS) unless told otherwise."""

RESIDUAL_BOUND = 1e-12
"""Relative characteristic residual printed as "<= 1e-12": the refined roots' is ~1e-22, so
its rounding-level value (which differs between machines) is not printed."""


def configure(parser: argparse.ArgumentParser) -> None:
    thesis = DesignSpec()
    parser.add_argument("--beta", type=float, default=thesis.beta,
                        help="required decay rate beta [1/s] (eq. 151; thesis 0.1)")
    parser.add_argument("--wc", type=float, default=THESIS_CUTOFF,
                        help="RC low-pass cut-off [rad/s] (eq. 137; thesis 20 pi)")
    parser.add_argument("--period", type=float, default=THESIS_PERIOD,
                        help="reference period L_Ref [s]; the delay L follows from eq. 139")
    parser.add_argument("--sample-time", type=float, default=SAMPLE_TIME,
                        help="sample time of the implementation [s] (default 1 ms)")
    parser.add_argument("--state-weight", type=comma_separated(3, "E1,E2,E3"),
                        default=thesis.state_weight, metavar="E1,E2,E3",
                        help="diagonal of E (eq. 168; thesis 0,0,10)")
    parser.add_argument("--input-weight", type=float, default=thesis.input_weight,
                        help="F (eq. 159; thesis 1e-4)")
    parser.add_argument("--solver", choices=sorted(SOLVER_SETTINGS), default=thesis.solver)
    parser.add_argument("--gains", type=comma_separated(3, "KP,KD,KRC"), metavar="KP,KD,KRC",
                        help="check these gains instead of designing, e.g. --gains=-8.90e3,-3.03e2,2.38e3 (thesis)")
    parser.add_argument("--method", choices=METHODS, default=thesis.method,
                        help="guaranteed-cost: the thesis' design (eqs. 166-167); as-built: the same "
                             "design at the least input weight whose gains decay at beta and keep "
                             "--gain-margin in every loop as built")
    parser.add_argument("--gain-margin", type=float, default=thesis.gain_margin,
                        help="as-built method: factor the loop gain may grow by (default 2 = 6 dB)")
    real = Implementation()
    parser.add_argument("--latency", type=int, default=real.latency,
                        help="loops as built: samples from measurement to torque (default 1; 0: the thesis)")
    parser.add_argument("--velocity", choices=VELOCITY_ESTIMATORS, default=real.velocity,
                        help="loops as built: velocity estimate (default difference)")
    parser.add_argument("--velocity-cutoff", type=float, default=None, metavar="HZ",
                        help="loops as built: cut-off of the low-pass for --velocity filtered [Hz]")
    parser.add_argument("--as-built-sample-times", type=_sample_times, default=AS_BUILT_SAMPLE_TIMES,
                        metavar="TS[,TS...]", help="sample times of the loops as built [s] (default 0.001,0.002)")
    parser.add_argument("--require-as-built", action="store_true",
                        help="reject a guaranteed-cost design that is unstable in a loop as built (exit 2)")


def _sample_times(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        values = ()
    if not values or not all(math.isfinite(v) and v > 0.0 for v in values):
        raise argparse.ArgumentTypeError(
            f"expected sample times [s] (positive numbers separated by commas), got {text!r}")
    return values


def main(args: argparse.Namespace) -> int:
    with np.errstate(all="ignore"):  # a check that overflows fails with its own one-line reason
        return _main(args)


def _main(args: argparse.Namespace) -> int:
    try:
        loop = LoopSpec.from_period(period=args.period, wc=args.wc, sample_time=args.sample_time)
        built = tuple(Implementation(latency=args.latency, velocity=args.velocity,
                                     velocity_cutoff=args.velocity_cutoff, sample_time=ts)
                      for ts in args.as_built_sample_times)
        required = args.method == "as-built" or args.require_as_built
        spec = DesignSpec(loop=loop, beta=args.beta, state_weight=args.state_weight,
                          input_weight=args.input_weight, solver=args.solver, method=args.method,
                          implementations=built if required else (), gain_margin=args.gain_margin)
        print(f"loop: wc = {loop.wc:.6g} rad/s, L_Ref = {args.period:g} s -> L = {loop.delay:.6f} s "
              f"(eq. 139), Ts = {loop.sample_time:g} s, D = {loop.delay_samples} samples; "
              f"beta = {spec.beta:g} 1/s", flush=True)
        started = time.perf_counter()
        diagnostics = ""
        if args.gains is not None:
            print("checking the given gains (roots of the delay equation, sampled loops) ...", flush=True)
            gains = RepetitiveGains(*args.gains)
            report = check_gains(gains, spec)
            print(_format_gains(gains))
            margins: tuple[SampledCheck, ...] = ()
        else:
            print(f"solving the LMI of eq. 166 with {spec.solver} ({spec.method}) and checking "
                  "the gains ...", flush=True)
            design = design_gains(spec)
            report, gains, margins = design.stability, design.gains, design.margins
            print(_format_design(design))
            spread = np.max(np.abs(np.array(design.solver_kbar) / design.gains.kbar - 1.0))
            diagnostics = (f"; {design.solver} reached relative tolerance {design.tolerance:.0e} "
                           f"in {design.solve_seconds:.2f} s, its own Kbar {spread:.1e} from "
                           "the refined optimum")
        as_built = report.as_built or tuple(sampled_check(gains, loop, i) for i in built)
        print(_format_report(report))
        print(_format_loops(gains, loop, as_built, margins, spec.gain_margin, required, args.period))
        print(f"({time.perf_counter() - started:.1f} s{diagnostics})")
    except (DesignError, StabilityCheckError) as error:
        print(f"python -m wamrc design: error: {error}", file=sys.stderr)
        return 2
    if args.gains is not None:
        return 0 if report.ok and all(check.stable for check in as_built) else 1
    return 0


def _format_gains(gains: RepetitiveGains) -> str:
    k1, k2, k3 = gains.kbar
    return (f"gains: KP = {gains.kp:.6e} 1/s^2, KD = {gains.kd:.6e} 1/s, Krc = {gains.krc:.6e} 1/s^2\n"
            f"       Kbar = [{k1:.6e}, {k2:.6e}, {k3:.6e}] (eq. 144)")


def _format_design(design: Design) -> str:
    """Only what the problem determines (wamrc.design.lmi, "Reproducibility"): the solver's
    tolerance tier and timings, which may differ between machines, are left to the last line."""
    c = design.certificate
    method = ([] if design.spec.method != "as-built" else [
        (f"method: as-built; input weight F = {design.spec.input_weight:.9g}, the least F from "
         f"the one given at which the gains decay at beta and keep a gain margin of "
         f"{design.spec.gain_margin:g} in every loop as built (wamrc.design.lmi)")])
    curvature, directions = np.linalg.eigh(cost_curvature(design))
    flattest = directions[:, 0] * np.sign(directions[np.argmax(np.abs(directions[:, 0])), 0])
    stationary = ("= 0 (stationary)" if abs(c.slope) <= STATIONARY_SLOPE
                  else f"= {c.slope:.1e} (NOT stationary)")
    return "\n".join([
        _format_gains(design.gains), *method,
        (f"solver: {design.solver}, status {design.status}; optimum refined on its Riccati "
         "equation (wamrc.design.lmi):"),
        f"  nu = {c.multiplier:.9g}, d trace(P)/d nu {stationary}",
        (f"certificate: certified E[J] = trace(P) = {c.cost_bound:.9g} (lambda = 1); in the "
         "coordinates T^-1 xbar, T = diag(1, wc, 1):"),
        f"  max eig of eq. 166 = {c.lmi_max_eigenvalue:.1e} (< 0)",
        (f"  min eig W = {c.w_min_eigenvalue:.3e}, cond W = {c.w_condition:.3e}; "
         f"min eig S = {c.s_min_eigenvalue:.3e}, cond S = {c.s_condition:.3e}"),
        ("  flatness: trace(P) at Kbar (1 + x) exceeds it by x^T H x / 2, eig H = "
         + ", ".join(f"{value:.3g}" for value in curvature) + ","),
        f"  flattest along x ~ ({', '.join(f'{v:.2f}' for v in flattest)})",
    ])


def _format_report(report: StabilityReport) -> str:
    lines = ["continuous loop (delay equation, eq. 146): rightmost roots"]
    for root in report.rightmost_roots:
        pair = f" +- {root.imag:.6f}j" if root.imag > 0 else ""
        lines.append(f"  {root.real:+.6f}{pair}")
    sizes = ", ".join(str(c.collocation_size) for c in report.convergence)
    residual = (f"<= {RESIDUAL_BOUND:.0e}" if report.characteristic_residual <= RESIDUAL_BOUND
                else f"{report.characteristic_residual:.1e} (> {RESIDUAL_BOUND:.0e})")
    lines.append(f"  collocation sizes {sizes}; relative residual {residual}")
    verdict = "meets" if report.meets_decay else "FAILS"
    lines.append(f"  decay rate {report.decay_rate:.6f} 1/s ({verdict} beta = {report.required_decay:g})")
    z = report.sampled_dominant
    verdict = "stable" if report.sampled_stable else "UNSTABLE"
    lines.append(f"sampled loop (Ts = {report.loop.sample_time:g} s, {3 + 2 * report.loop.delay_samples} "
                 f"states): spectral radius {report.sampled_radius:.9f} at z = {z.real:.6f} +- "
                 f"{abs(z.imag):.6f}j ({verdict})")
    return "\n".join(lines)


def _format_loops(gains: RepetitiveGains, loop: LoopSpec, as_built: tuple[SampledCheck, ...],
                  margins: tuple[SampledCheck, ...], gain_margin: float, required: bool,
                  period: float) -> str:
    """The thesis' idealised loop and the loops as built side by side: states, spectral radius,
    growth rate of the slowest mode, |S| at the task frequency 1 / L_Ref, verdict."""
    idealised = Implementation.thesis()
    rows = [(sampled_check(gains, loop, idealised), "idealised (thesis)")]
    rows += [(check, "as built") for check in as_built]
    frequency = 1.0 / period
    lines = [f"sampled loops, the thesis' idealised one and as built (|S|: input-disturbance "
             f"sensitivity at 1/L_Ref = {frequency:g} Hz):",
             f"  {'loop':<20}{'Ts [s]':<8}{'latency':<9}{'velocity':<19}{'states':<8}"
             f"{'spectral radius':<17}{'growth [1/s]':<15}{'|S| [dB]':<10}verdict"]
    for check, kind in rows:
        i = check.implementation
        velocity = i.velocity if i.velocity != "filtered" else f"filtered {i.velocity_cutoff:g} Hz"
        s = abs(sensitivity(gains, loop, frequency, i))
        lines.append(f"  {kind:<20}{check.loop.sample_time:<8g}{i.latency:<9d}{velocity:<19}"
                     f"{check.states:<8d}{check.radius:<17.9f}{check.growth_rate:<+15.6f}"
                     f"{20.0 * math.log10(s):<10.1f}{'stable' if check.stable else 'UNSTABLE'}")
    failing = [check for check in as_built if not check.stable]
    if failing and not required:
        lines.append("  as built: UNSTABLE at Ts = " + ", ".join(f"{c.loop.sample_time:g} s" for c in failing)
                     + "; these gains are certified for the idealised loop only (--method as-built "
                     "designs for the loops as built, --require-as-built rejects such a design)")
    for margin in margins:
        lines.append(f"  margin: Ts = {margin.loop.sample_time:g} s with the gains x "
                     f"{gain_margin:g}: spectral radius {margin.radius:.9f} (<= 1 required)")
    return "\n".join(lines)

