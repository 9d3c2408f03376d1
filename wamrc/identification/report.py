"""The report of one identification (`python -m wamrc identify ... --report DIR`):

- parameters.csv: per base parameter its expression over the standard parameters
  (gen.base_parameters), the LS estimate and its standard deviation, K pi of the consistent
  estimate, and with --truth the true value and the LS error;
- report.md: the data, the fit per joint, the held-out prediction (--validate), the links the LS
  estimate leaves physically inconsistent, the timings;
- torque_heldout.png (with --validate): measured and predicted torque per joint on the held-out log;
- parameter_errors.png: each LS estimate's deviation from the truth (--truth) or, without it, from
  the robot file, in units of its standard deviation, with the 3-sigma band.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from gen.drives import parameter_values
from gen.files import write_atomically
from gen.robot import Robot
from wamrc.experiments.figures import label_axes, new_figure, save_figure
from wamrc.identification.consistent import inconsistent_links
from wamrc.identification.identify import Identification, Regression


def write_report(folder: Path, identification: Identification, validation: Regression | None,
                 truth: Robot | None) -> list[Path]:
    """Write the report's files into `folder` (created); returns their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    base = identification.model.base
    beta_true = base.values(parameter_values(truth, identification.model.drives)) if truth is not None else None
    paths = [folder / "parameters.csv", folder / "report.md"]
    write_atomically(paths[0], _parameters_csv(identification, beta_true))
    write_atomically(paths[1], _markdown(identification, validation, beta_true))
    if validation is not None:
        paths.append(_heldout_figure(folder / "torque_heldout.png", identification, validation))
    reference = beta_true if beta_true is not None else base.values(identification.model.nominal)
    paths.append(_errors_figure(folder / "parameter_errors.png", identification, reference, truth is not None))
    return paths


def _parameters_csv(identification: Identification, beta_true: np.ndarray | None) -> str:
    ls, base = identification.ls, identification.model.base
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["index", "expression", "beta_ls", "sigma_ls", "beta_sdp"]
                    + (["beta_true", "error_ls"] if beta_true is not None else []))
    for k, expression in enumerate(base.expressions()):
        row = [k + 1, expression, repr(float(ls.beta[k])), repr(float(ls.sigma[k])),
               repr(float(identification.beta_sdp[k]))]
        if beta_true is not None:
            row += [repr(float(beta_true[k])), repr(float(ls.beta[k] - beta_true[k]))]
        writer.writerow(row)
    return buffer.getvalue()


def _percent(values: np.ndarray) -> str:
    return " | ".join(f"{100.0 * value:.3g}" for value in values)


def _markdown(identification: Identification, validation: Regression | None, beta_true: np.ndarray | None) -> str:
    model, ls = identification.model, identification.ls
    n = model.robot.ndof
    joints = " | ".join(f"joint {j + 1}" for j in range(n))
    rule = "|".join(["---"] * (n + 1))
    lines = [f"# Identification of {model.robot.name}", "",
             f"Data: {identification.data.log.path.name}, {identification.data.log.samples} samples; "
             f"{model.base.count} base parameters, {ls.weighting.upper()}; consistent estimate with prior weight "
             f"{identification.prior_weight:g}.", "",
             "RMS torque residual relative to the RMS torque [%]:", "",
             f"| estimate | {joints} |", f"|{rule}|",
             f"| LS, estimation data | {_percent(ls.relative_residual)} |",
             f"| SDP, estimation data | {_percent(identification.relative_residual(identification.beta_sdp))} |"]
    if validation is not None:
        lines += [f"| LS, held-out {validation.log.path.name} | "
                  f"{_percent(identification.relative_residual(ls.beta, validation))} |",
                  f"| SDP, held-out {validation.log.path.name} | "
                  f"{_percent(identification.relative_residual(identification.beta_sdp, validation))} |"]
    inconsistent = inconsistent_links(identification.pi_ls, n)
    lines += ["", f"Links physically inconsistent (pseudo-inertia not positive semi-definite): LS estimate "
                  f"(nominal-completed) {', '.join(map(str, inconsistent)) if inconsistent else 'none'}; SDP "
                  f"estimate {', '.join(map(str, inconsistent_links(identification.pi, n))) or 'none'}.", ""]
    if beta_true is not None:
        z = (ls.beta - beta_true) / ls.sigma
        lines += [f"LS errors against the truth: {np.mean(np.abs(z) <= 3.0):.0%} of the base parameters within "
                  f"3 sigma, largest |error| / sigma {np.abs(z).max():.3g}.", ""]
    lines += [f"Time: least squares {identification.seconds['least_squares']:.2f} s, consistent estimate "
              f"{identification.seconds['consistent']:.2f} s.", "",
              "Per base parameter: parameters.csv.", ""]
    return "\n".join(lines)


def _heldout_figure(path: Path, identification: Identification, validation: Regression) -> Path:
    n = identification.model.robot.ndof
    figure, axes = new_figure(rows=n, title=f"Held-out torque: {validation.log.path.name}", size=(9.0, 1.0 + 1.6 * n))
    t = validation.log.t[validation.filtering.kept(validation.log.samples)]
    predicted = validation.regressor @ identification.beta_sdp
    for j in range(n):
        axes[j].plot(t, validation.torque[:, j], color="black", linewidth=1.0, label="measured (filtered)")
        axes[j].plot(t, predicted[:, j], color="tab:blue", linewidth=0.8, linestyle="--", label="identified file")
        label_axes(axes[j], "time t [s]" if j == n - 1 else "", f"tau{j + 1} [N m]", legend=j == 0)
    return save_figure(figure, path)


def _errors_figure(path: Path, identification: Identification, reference: np.ndarray, truth: bool) -> Path:
    ls = identification.ls
    z = (ls.beta - reference) / ls.sigma
    index = np.arange(1, len(z) + 1)
    against = "truth" if truth else "robot file"
    figure, axes = new_figure(rows=1, title=f"LS base parameters against the {against}", size=(10.0, 4.0))
    axes[0].bar(index, z, color="tab:blue", label="(beta_ls - beta_ref) / sigma")
    axes[0].axhline(3.0, color="tab:red", linestyle="--", label="3 sigma")
    axes[0].axhline(-3.0, color="tab:red", linestyle="--")
    label_axes(axes[0], "base parameter", "error / standard deviation")
    return save_figure(figure, path)
