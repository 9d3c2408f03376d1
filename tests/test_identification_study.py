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

import numpy as np
import pytest

from gen.robot import load
from wamrc.__main__ import main as wamrc_main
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
    assert (quick / "table3_joint2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    numbers = read_numbers(quick / "study.csv")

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
