"""`python -m wamrc identification-study` (wamrc.identification.study): excite -> collect ->
identify -> validate -> regenerate -> rerun Table 3's CT row, from description D3.

- default run: the command as a process with --quick (short stages), then the generator as a
  process on the identified file (`python -m gen wam7_id.toml --out DIR`: exit 0, no warning);
  its files; the identified files checked physically consistent by numpy's eigenvalues of every
  link's COM inertia tensor (positive definite, triangle inequality), independent of the SDP's
  own check; the numbers of study.csv: the held-out torque error on joints 1-4 within 5 % of
  the RMS torque (data from MuJoCo), no inconsistent SDP link, the identified model's
  steady-state CT error on joint 2 within 2 x D0's and far below D3's (rollouts in MuJoCo);
- an --out that is a file: one line, exit 2, nothing written;
- slow: the full study (60 s CT runs) and the issue's targets.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

from types import SimpleNamespace

import numpy as np
import pytest
from figure_check import Drawn, assert_png_of, bars, curves
from matplotlib.figure import Figure

from gen.robot import load
from wamrc.__main__ import main as wamrc_main
from wamrc.experiments import figures as figures_module
from wamrc.identification.study import FULL, HELDOUT_TARGET, LOOP_TARGET, run_study

ROOT = Path(__file__).resolve().parents[1]


def read_numbers(path: Path) -> dict[str, dict]:
    """study.csv as {quantity: {joint or '': value}}."""
    numbers: dict[str, dict] = {}
    with path.open() as file:
        for row in csv.DictReader(file):
            numbers.setdefault(row["quantity"], {})[int(row["joint"]) if row["joint"] else ""] = float(row["value"])
    return numbers


def assert_consistent(path: Path) -> None:
    """Every link of the robot file at `path` is a real rigid body: mass > 0, the COM inertia
    tensor positive definite and its principal moments meeting the triangle inequality."""
    for link in load(path).links:
        ixx, iyy, izz, ixy, ixz, iyz = link.inertia
        moments = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
        assert link.mass > 0.0 and moments.min() > 0.0
        assert moments[0] + moments[1] >= moments[2]


def table_row(text: str, label: str) -> list[float]:
    """The numbers of the Markdown table row that starts with `label`."""
    line = next(line for line in text.splitlines() if line.startswith(f"| {label} |"))
    return [float(cell) for cell in line.strip("|").split("|")[1:]]


def assert_report_is_the_numbers(folder: Path, numbers: dict[str, dict]) -> None:
    """report.md's tables and counts are study.csv's numbers (to their printed digits), and the
    LS errors it counts are those of noisy/parameters.csv."""
    report = (folder / "report.md").read_text()
    for label, quantity in (("LS, estimation data", "fit_rms_error_ls_relative"),
                            ("LS, held out", "heldout_rms_error_ls_relative"),
                            ("SDP (the identified file), held out", "heldout_rms_error_sdp_relative")):
        printed = table_row(report, label)
        assert printed == [round(100.0 * numbers[quantity][j], 2) for j in range(1, 8)], label
    d0 = numbers["table3_ct_e17_joint2_D0"][2]
    for name in ("D0", "D3", "identified"):
        value = numbers[f"table3_ct_e17_joint2_{name}"][2]
        assert table_row(report, name) == [float(f"{value:.4g}"), float(f"{value / d0:.3g}")], name
    with (folder / "noisy" / "parameters.csv").open() as file:
        rows = list(csv.DictReader(file))
    z = np.array([(float(row["beta_ls"]) - float(row["beta_true"])) / float(row["sigma_ls"]) for row in rows])
    count = len(rows)
    assert numbers["base_parameters"][""] == count
    assert numbers["ls_within_3_sigma_fraction"][""] == pytest.approx(np.mean(np.abs(z) <= 3.0), abs=1e-15)
    assert f"{np.sum(np.abs(z) <= 3.0)} of {count} errors within 3 sigma" in report
    beyond = [line for line in report.splitlines() if line.startswith("| ") and ": " in line.split("|")[1]]
    assert len(beyond) == np.sum(np.abs(z) > 3.0)
    if numbers["links_inconsistent_sdp"][""] == 0:
        assert "; SDP estimate none." in report


def test_table3_figure_draws_the_three_runs(tmp_path, monkeypatch):
    """table3_joint2.png: one bar per controller's model, the joint-2 integral, and abs(e_2(t))
    of each run (study._figure on stand-in runs)."""
    from wamrc.identification import study as study_module

    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 20.0, 201)
    runs = {name: SimpleNamespace(time=t, error=rng.standard_normal((201, 7)) * scale)
            for name, scale in (("D0", 1e-3), ("D3", 1e-1), ("identified", 2e-3))}
    integrals = {"D0": 0.0127, "D3": 1.06, "identified": 0.0128}
    stand_in = SimpleNamespace(table3=runs, e17=integrals.__getitem__)
    drawn = Drawn(monkeypatch, figures_module)
    study_module._figure(tmp_path / "table3_joint2.png", stand_in)
    top, bottom = drawn["table3_joint2.png"].axes[:2]
    np.testing.assert_array_equal(bars(top), list(integrals.values()))
    lines = curves(bottom)
    assert list(lines) == list(runs)
    for name, run in runs.items():
        np.testing.assert_array_equal(lines[name][0], t)
        np.testing.assert_allclose(lines[name][1], np.abs(run.error[:, 1]) + 1e-12, rtol=1e-15)


def test_quick_study_through_the_commands(tmp_path):
    """One test (the chain runs once, whichever worker takes it): the command, its files, the
    generator on its identified file, consistency and the targets on the short case."""
    quick = tmp_path / "study"
    completed = subprocess.run([sys.executable, "-m", "wamrc", "identification-study", "--quick", "--out", str(quick)],
                               cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert completed.returncode == 0, completed.stderr
    for name in ("report.md", "study.csv", "table3_joint2.png", "noisy/report.md", "noisy/parameters.csv",
                 "noisy/torque_heldout.png", "noisy/parameter_errors.png", "excitation_estimation.toml",
                 "excitation_heldout.toml", "noisy_estimation.csv", "noisy_heldout.csv", "loop.csv",
                 "wam7_friction_id.toml", "wam7_id.toml", "generated/wam7_id/manifest.json"):
        assert (quick / name).is_file(), name
    numbers = read_numbers(quick / "study.csv")
    assert_report_is_the_numbers(quick, numbers)
    for name, inches in (("table3_joint2.png", (9.0, 7.0)), ("noisy/torque_heldout.png", (9.0, 1.0 + 1.6 * 7)),
                         ("noisy/parameter_errors.png", (10.0, 4.0))):
        assert_png_of(quick / name, Figure(figsize=inches))

    # the identified file regenerates: `python -m gen FILE --out DIR`, exit 0, no warning
    generated = tmp_path / "generated"
    completed = subprocess.run([sys.executable, "-m", "gen", str(quick / "wam7_id.toml"), "--out", str(generated)],
                               cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr
    assert "warning" not in completed.stderr
    assert (generated / "wam7_id" / "wam7_id_dynamics.c").is_file()
    assert numbers["regeneration_warnings"][""] == 0.0

    # physically consistent: the SDP's count, and every link of both identified files by numpy
    assert numbers["links_inconsistent_sdp"][""] == 0.0
    assert numbers["links_inconsistent_ls"][""] >= 1.0  # what the SDP is for, even on the short case
    assert_consistent(quick / "wam7_friction_id.toml")
    assert_consistent(quick / "wam7_id.toml")

    # the targets, on the short case
    heldout = numbers["heldout_rms_error_sdp_relative"]
    assert all(heldout[j] <= HELDOUT_TARGET for j in (1, 2, 3, 4)), heldout
    d0, d3 = numbers["table3_ct_e17_joint2_D0"][2], numbers["table3_ct_e17_joint2_D3"][2]
    identified = numbers["table3_ct_e17_joint2_identified"][2]
    assert identified <= LOOP_TARGET * d0 and identified < 0.1 * d3


def test_an_out_that_is_a_file_is_one_line_and_exit_2(tmp_path, capsys):
    out = tmp_path / "taken"
    out.write_text("not a folder")
    with pytest.raises(SystemExit) as exit_:
        wamrc_main(["identification-study", "--quick", "--out", str(out)])
    assert exit_.value.code == 2
    assert capsys.readouterr().err == f"python -m wamrc identification-study: error: {out}: --out: exists and is not a folder\n"
    assert out.read_text() == "not a folder" and sorted(tmp_path.iterdir()) == [out]


@pytest.mark.slow
def test_full_study_meets_the_issues_targets(tmp_path):
    study = run_study(tmp_path, FULL, progress=False)
    assert np.all(study.heldout_sdp[:4] <= HELDOUT_TARGET), study.heldout_sdp
    assert study.inconsistent_sdp == () and study.generation_warnings == ()
    assert study.e17("identified") <= LOOP_TARGET * study.e17("D0"), {name: study.e17(name) for name in study.table3}
    assert_consistent(tmp_path / "wam7_id.toml")
