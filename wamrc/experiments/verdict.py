"""What an experiment's run is worth: the certificate of its gains in its own loop as built (before
the rollout) and the verdict on the rollout (after it).

Certificates (`certificates`): for every distinct gain set of the experiment, the spectral radius
of the linearised joint's sampled loop as built (wamrc.design.stability; the experiment's sample
time, its actuator delay as latency and its velocity estimator: runner.loop_as_built) with the
nominal input gain 1: the repetitive law's full loop (sampled_check, with the RC's wc and L) on
the joints under RC, the computed torque's error loop (computed_torque_radius) on the others.
Below 1 the linear loop is stable; encoder quantisation, noise, saturation, jitter, missed
samples and model error are not in it (the robustness study measures those). Gains from the
as-built design are certified in this loop by construction; the thesis' gains and gains given by
hand are not, which is what the check is for: `python -m wamrc run` prints one warning line per
failing loop and, with --require-as-built, refuses the experiment (exit 2) before it runs.

Verdict (`findings`): a rollout is reported as not to be trusted when it is not bounded (its
steady-state peak |e| reaches runner.BOUND, or the C controller's supervisor latched a fault)
or when a joint reaches its position limit (MuJoCo's joint limit then pushes the arm: the
tracking numbers include a collision). Each finding is one clause; `python -m wamrc run` prints
them on one line on stderr, records them in metrics.json and exits with EXIT_UNBOUNDED (3)
unless --allow-unbounded. A rollout that MuJoCo cannot continue (runner's DivergedError) has no
results: one line, EXIT_UNBOUNDED, always.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from wamrc.experiments.runner import BOUND, Resolved, Rollout, loop_as_built

EXIT_UNBOUNDED = 3
"""The exit status of a run that is not bounded, diverged or reached a joint limit."""


def diverged(command: str, what: object, error: Exception) -> int:
    """A rollout MuJoCo could not continue has no results: one `unbounded` line on stderr naming
    `what` (the experiment, or the file that was to be written) and EXIT_UNBOUNDED."""
    print(f"python -m wamrc {command}: unbounded: {what}: {error}; nothing written (exit {EXIT_UNBOUNDED})",
          file=sys.stderr)
    return EXIT_UNBOUNDED


@dataclass(frozen=True)
class LoopCertificate:
    """The certificate of one gain set in the experiment's loop as built: the law ("rc" or "ct"),
    the joints (1-based) that run it, its gains (RC: KP, KD, Krc; CT: KP, KD) and the spectral
    radius of the sampled loop."""

    law: str
    joints: tuple[int, ...]
    gains: tuple[float, ...]
    radius: float
    loop: str

    @property
    def stable(self) -> bool:
        return self.radius < 1.0

    def describe(self) -> str:
        """One line: the law, its gains, the joints, the spectral radius and the verdict."""
        names = ("KP", "KD", "Krc") if self.law == "rc" else ("KP", "KD")
        gains = ", ".join(f"{name} = {value:.5g}" for name, value in zip(names, self.gains))
        joints = ", ".join(map(str, self.joints))
        verdict = "stable" if self.stable else "UNSTABLE"
        return (f"{self.law.upper()} ({gains}) on joint{'s' if len(self.joints) > 1 else ''} {joints}: spectral "
                f"radius {self.radius:.6f} in the loop as built ({self.loop}): {verdict}")


def certificates(resolved: Resolved) -> tuple[LoopCertificate, ...]:
    """The certificate of every distinct gain set of `resolved` (module docstring)."""
    from wamrc.control.gains import RepetitiveGains
    from wamrc.design.stability import LoopSpec, StabilityCheckError, computed_torque_radius, sampled_check

    spec, gains = resolved.spec, resolved.gains
    implementation = loop_as_built(spec)
    groups: dict[tuple, list[int]] = {}
    for j, repetitive in enumerate(resolved.repetitive):
        key = (("rc", float(gains.rc_kp[j]), float(gains.rc_kd[j]), float(gains.rc_krc[j])) if repetitive
               else ("ct", float(gains.ct_kp[j]), float(gains.ct_kd[j])))
        groups.setdefault(key, []).append(j + 1)
    result = []
    for (law, *values), joints in groups.items():
        try:
            if law == "rc":
                loop = LoopSpec(wc=spec.controller.cutoff, delay=resolved.delay, sample_time=spec.sample_time)
                radius = sampled_check(RepetitiveGains(*values), loop, implementation).radius
            else:
                radius = computed_torque_radius(*values, spec.sample_time, implementation)
        except StabilityCheckError:
            radius = np.inf  # the roots did not converge: not certified
        result.append(LoopCertificate(law, tuple(joints), tuple(values), radius, implementation.describe()))
    return tuple(result)


def findings(rollout: Rollout) -> list[str]:
    """What makes the rollout untrustworthy (module docstring), one clause each; [] if nothing."""
    summary = rollout.summary()
    clauses = []
    if rollout.info.get("fault"):
        clauses.append(f"the controller's supervisor latched fault {rollout.info['fault']}")
    if summary["e_peak"] >= BOUND:
        clauses.append(f"not bounded: steady-state peak |e| = {summary['e_peak']:.3g} rad >= {BOUND:g} rad "
                       f"(from {rollout.steady_from:g} s)")
    position = rollout.info.get("limits", {}).get("position", [])
    clauses += [f"joint {j + 1} at its position limit for {count} sample{'s' if count != 1 else ''}"
                for j, count in enumerate(position) if count]
    return clauses
