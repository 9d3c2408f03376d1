"""What the identification refuses or warns about beyond the log's format (wamrc.identification.log):
data that cannot be what the robot file describes, a fit it cannot honestly give, and an output
the generator would refuse. `python -m wamrc identify` runs these; each finding is one line.

Before the estimation (`zero_torque`, `position_warnings`):
- a torque column that is zero in every sample is an error: there is nothing to fit (a missing
  or unconnected sensor), which the estimation would otherwise report as a motion that does not
  excite the model;
- a joint position outside the robot file's limits by more than LIMIT_SLACK, or a revolute joint
  without limits that spans more than a turn, is a warning: q in degrees, or another zero.

After the estimation (`torque_warnings`, `fit_problem`), with the robot file's own torque on the
logged motion, tau_0 = Yb(q, qd, qdd) beta_0 (its parameters, filtered like the data):
- the measured torque's RMS more than SCALE_FACTOR times or less than 1 / SCALE_FACTOR times
  tau_0's on a joint is a warning (N m against mN m, a gear ratio applied twice or not at all);
- a correlation with tau_0 below ANTI_CORRELATION is a warning (a sign-flipped column);
- least squares leaving more than POOR_FIT of a joint's RMS torque unexplained is a warning
  (noise larger than the torque, or data that are not this robot's dynamics in these units);
- "not excited" (the regressor does not determine the base parameters: least_squares'
  ExcitationError, a property of the motion alone) and "does not fit" are told apart: the fit is
  refused when the physically consistent estimate, the identified file, leaves more than
  `limit` (default FIT_LIMIT = 100 %, `--max-residual`) of some joint's RMS torque unexplained,
  i.e. does worse than predicting no torque at all, and FIT_GAP more than least squares does:
  then only physically impossible parameters explain the torque (a sign-flipped or mis-scaled
  column). A joint whose torque is all noise leaves about 100 % to both and is not refused.

The written file (`generator_problem`): the identified robot file's text is validated by the
generator's own reader (gen.robot.from_bytes) before it is written, so `identify` never writes a
file `python -m gen` refuses. Drive parameters the SDP left below zero by no more than its
solver's tolerance (DRIVE_TOLERANCE of the largest of that kind: the constraint pi >= 0 met
to rounding) are set to zero first (`without_rounding_negatives`); anything else the
generator refuses is an error.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from typing import TYPE_CHECKING

from gen.drives import drive_kinds
from gen.robot import PARAMETERS_PER_LINK, Robot, RobotFileError, from_bytes
from wamrc.identification.log import Log

if TYPE_CHECKING:  # identify runs these checks: no import at run time
    from wamrc.identification.identify import Identification

FIT_LIMIT = 1.0
"""The largest share of a joint's RMS torque the identified file may leave unexplained."""
FIT_GAP = 0.1
"""... beyond least squares' share, before the fit is refused."""
POOR_FIT = 0.5
SCALE_FACTOR = 10.0
ANTI_CORRELATION = -0.5
LIMIT_SLACK = 0.1
"""rad or m beyond a joint's limits before its positions are suspect."""
DRIVE_TOLERANCE = 1e-6


def zero_torque(log: Log) -> str | None:
    """The error of a torque column that is zero in every sample (module docstring), or None."""
    for j in range(log.ndof):
        if not np.any(log.tau[:, j]):
            return f"{log.path}: tau{j + 1}: zero in every sample: nothing to fit (a missing or unconnected torque sensor?)"
    return None


def position_warnings(robot: Robot, log: Log) -> list[str]:
    """The warnings of the log's positions (module docstring)."""
    warnings = []
    for j, link in enumerate(robot.links):
        low, high = float(log.q[:, j].min()), float(log.q[:, j].max())
        if link.limits is not None and (low < link.limits[0] - LIMIT_SLACK or high > link.limits[1] + LIMIT_SLACK):
            unit = "rad" if link.revolute else "m"
            guess = "degrees" if link.revolute else "millimetres"
            warnings.append(f"{log.path}: q{j + 1}: spans [{low:.4g}, {high:.4g}] {unit}, outside the joint's limits "
                            f"[{link.limits[0]:g}, {link.limits[1]:g}] in {robot.source.name} ({guess}, or another "
                            "zero?)")
        elif link.limits is None and link.revolute and high - low > 2.0 * math.pi:
            warnings.append(f"{log.path}: q{j + 1}: spans {high - low:.4g} rad, more than a turn (degrees?)")
    return warnings


def _model_torque(identification: Identification) -> np.ndarray:
    """tau_0 of the module docstring on the estimation's (filtered, decimated) samples."""
    model = identification.model
    return identification.data.regressor @ model.base.values(model.nominal)


def torque_warnings(identification: Identification) -> list[str]:
    """The measured torque against the robot file's own on the same motion (module docstring)."""
    measured, predicted = identification.data.torque, _model_torque(identification)
    path = identification.data.log.path
    warnings = []
    for j in range(measured.shape[1]):
        rms, expected = (float(np.sqrt(np.mean(x[:, j] ** 2))) for x in (measured, predicted))
        if expected > 0.0 and not 1.0 / SCALE_FACTOR <= rms / expected <= SCALE_FACTOR:
            warnings.append(f"{path}: tau{j + 1}: RMS {rms:.3g} N m, {rms / expected:.4g} times what "
                            f"{identification.model.robot.source.name} gives on this motion ({expected:.3g} N m): "
                            "another unit (mN m?) or gear ratio?")
        spread = np.std(measured[:, j]) * np.std(predicted[:, j])
        if spread > 0.0:
            correlation = float(np.mean((measured[:, j] - measured[:, j].mean())
                                        * (predicted[:, j] - predicted[:, j].mean())) / spread)
            if correlation < ANTI_CORRELATION:
                warnings.append(f"{path}: tau{j + 1}: correlation {correlation:.2f} with the robot file's torque on "
                                "this motion (a sign-flipped column?)")
    return warnings


def fit_warnings(identification: Identification) -> list[str]:
    """Least squares' poor fits (module docstring)."""
    least_squares = identification.ls.relative_residual
    return [f"{identification.data.log.path}: tau{j + 1}: least squares leaves {share:.0%} of the RMS torque "
            "unexplained (noise larger than the torque, or data that are not this robot's dynamics in these units?)"
            for j, share in enumerate(least_squares) if share > POOR_FIT]


def fit_problem(identification: Identification, limit: float = FIT_LIMIT) -> str | None:
    """Why the fit is refused (module docstring), or None."""
    consistent = identification.relative_residual(identification.beta_sdp)
    least_squares = identification.ls.relative_residual
    refused = [j for j in range(len(consistent)) if not (consistent[j] <= limit or
                                                         consistent[j] <= least_squares[j] + FIT_GAP)]
    if not refused:
        return None
    j = max(refused, key=lambda k: consistent[k] - least_squares[k])
    return (f"{identification.data.log.path}: tau{j + 1}: the torque does not fit a physical model: the identified "
            f"file leaves {consistent[j]:.0%} of joint {j + 1}'s RMS torque unexplained, least squares "
            f"{least_squares[j]:.0%} (at most {limit:.0%}, --max-residual): only physically impossible parameters "
            "explain it (a sign-flipped or mis-scaled torque column?)")


def generator_problem(text: str, out: Path) -> tuple[Robot | None, str | None]:
    """(the Robot the generator reads from the identified file's `text`, None) or (None, why it
    refuses it) (module docstring)."""
    try:
        return from_bytes(text.encode("utf-8"), out), None
    except RobotFileError as error:
        return None, (f"{out}: {error.field}: the identified parameters are not a valid robot file ({error.reason}); "
                      "nothing written")


def without_rounding_negatives(identification: Identification) -> Identification:
    """The identification with its drive parameters that are negative within DRIVE_TOLERANCE of
    the largest of their kind set to zero (module docstring)."""
    robot = identification.model.robot
    kinds = drive_kinds(robot) if identification.model.drives else ()
    if not kinds:
        return identification
    pi = identification.pi.copy()
    drives = pi[PARAMETERS_PER_LINK * robot.ndof:].reshape(len(kinds), robot.ndof)
    scale = np.abs(drives).max(axis=1, keepdims=True)
    drives[(drives < 0.0) & (drives >= -DRIVE_TOLERANCE * scale)] = 0.0
    return dataclasses.replace(identification, pi=pi)
