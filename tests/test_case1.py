"""Case 1 (section 5.4): Table 1 reproduced entry by entry, with the errata handled explicitly.

The printed table is copied here literally (not imported) so that the test checks the module's
numbers against the thesis, not against themselves.
"""

from __future__ import annotations

import argparse
import cmath
import csv
import math

import numpy as np
import pytest
from figure_check import Drawn, curves

from wamrc.experiments import case1

# (d0, d1): int_17^60|e| RC, CT; int_17^60|u| RC, CT; int_0^60|e| RC, CT; int_0^60|u| RC, CT
PRINTED = {
    (0.0, 0.0): ("0,0028", "0,0000", "324,30", "324,20", "0,0044", "0,0000", "344,20", "344,00"),
    (0.0, 0.01): ("0,0028", "0,0032", "324,30", "324,10", "0,0044", "0,0054", "344,20", "343,80"),
    (0.0, 0.1): ("0,0028", "0,0317", "324,30", "323,00", "0,0044", "0,0534", "344,20", "342,10"),
    (0.01, 0.0): ("0,0028", "0,0050", "324,30", "324,00", "0,0044", "0,0034", "344,20", "343,90"),
    (0.1, 0.0): ("0,0028", "0,0496", "324,30", "322,40", "0,0044", "0,0341", "344,30", "342,80"),
    (0.01, 0.01): ("0,0028", "0,0082", "324,30", "323,90", "0,0044", "0,0088", "344,40", "343,70"),
    (0.1, 0.1): ("0,0028", "0,0809", "324,40", "321,20", "0,0044", "0,0872", "344,60", "340,90"),
}
COLUMNS = [(q, w, c) for w in ("17-60", "0-60") for q in ("e", "u") for c in ("RC", "CT")]
SWAPPED = {(0.0, 0.01): (0.01, 0.0), (0.01, 0.0): (0.0, 0.01),
           (0.0, 0.1): (0.1, 0.0), (0.1, 0.0): (0.0, 0.1)}
"""Errata: in the full-horizon CT columns these rows' printed values belong to the other row."""
NOT_REPRODUCED = {(0.1, 0.0): 344.24, (0.01, 0.01): 344.18, (0.1, 0.1): 344.34}
"""Full-horizon RC int|u| that we do not reproduce (case1.UNREPRODUCED): our value, to 0.01."""


def printed_value(text: str) -> float:
    return float(text.replace(",", "."))


def at_printed_resolution(value: float, quantity: str) -> float:
    """e is printed to 4 decimals; u to 4 significant digits (0.1), padded with a 0."""
    return round(value, 4 if quantity == "e" else 1)


@pytest.fixture(scope="module")
def runs() -> dict[str, case1.Run]:
    return {"RC": case1.run_repetitive(), "CT": case1.run_computed_torque(),
            "CT Euler": case1.run_computed_torque(continuous=False)}


def ours(run: case1.Run, row, quantity: str, window: str) -> float:
    return float(run.integrals[(quantity, window)][run.rows.index(row)])


def test_module_table_is_the_printed_table():
    assert case1.ROWS == tuple(PRINTED)
    assert case1.COLUMNS == tuple(COLUMNS)
    for row, texts in PRINTED.items():
        assert case1.THESIS_TABLE1[row] == tuple(printed_value(text) for text in texts)


def test_u_columns_are_printed_to_four_significant_digits():
    """CT at d = 0 has e = 0 and u = r'' exactly: int_17^60 |r''| = 103.2 pi = 324.212...,
    printed 324,20, so the u entries carry 0.1 resolution, not 0.01."""
    exact = 43 * 0.3 * (2 * math.pi) ** 2 * (2 / math.pi)
    assert exact == pytest.approx(103.2 * math.pi, rel=1e-15)
    assert round(exact, 1) == 324.2 and round(exact, 2) != 324.20
    assert all(text.endswith("0") for texts in PRINTED.values() for text, (q, _, _)
               in zip(texts, COLUMNS) if q == "u")


@pytest.mark.parametrize("row", list(PRINTED))
def test_table1_row(runs, row):
    """All 8 entries of one row, against the printed digits."""
    for text, (quantity, window, controller) in zip(PRINTED[row], COLUMNS):
        thesis = printed_value(text)
        value = ours(runs[controller], row, quantity, window)
        where = f"row {row}, int_{window}|{quantity}| {controller}"
        if controller == "CT" and window == "0-60" and row in SWAPPED:
            partner = ours(runs["CT"], SWAPPED[row], quantity, window)
            assert at_printed_resolution(partner, quantity) == thesis, where
            assert at_printed_resolution(value, quantity) != thesis, f"{where}: no longer swapped?"
        elif controller == "RC" and quantity == "u" and window == "0-60" and row in NOT_REPRODUCED:
            assert round(value, 2) == NOT_REPRODUCED[row], where
            assert at_printed_resolution(value, quantity) != thesis, where
        else:
            assert at_printed_resolution(value, quantity) == thesis, (where, value)


def test_compare_agrees_with_this_test(runs):
    """"ours" is our value for the entry's own row; a swapped entry names the row whose value
    of ours the thesis prints there, and gives that value."""
    entries = case1.compare(runs["RC"], runs["CT"])
    assert len(entries) == 56
    assert sum(entry.reproduced for entry in entries) == 53
    assert sum(entry.matches for entry in entries) == 45
    for entry in entries:
        quantity, window, controller = entry.column
        assert entry.ours == ours(runs[controller], entry.row, quantity, window)
    not_reproduced = {(entry.row, entry.column) for entry in entries if not entry.reproduced}
    assert not_reproduced == {(row, ("u", "0-60", "RC")) for row in NOT_REPRODUCED}
    assert all(entry.cause for entry in entries if not entry.matches)
    swapped = [entry for entry in entries if entry.flag == "swap"]
    assert {(entry.row, entry.column[:2]) for entry in swapped} == {
        (row, (quantity, "0-60")) for row in SWAPPED for quantity in ("e", "u")}
    for entry in swapped:
        assert entry.column[1:] == ("0-60", "CT") and entry.matching_row == SWAPPED[entry.row]
        assert entry.matching_value == ours(runs["CT"], entry.matching_row, *entry.column[:2])
        assert f"row ({entry.matching_row[0]:g}, {entry.matching_row[1]:g})" in entry.cause


def test_swapped_cell_shows_our_value_for_its_own_row(runs):
    """Issue: row (0, 0.01), int_0-60 |e| CT showed 0.0054 as ours, the value of row
    (0.01, 0); ours for (0, 0.01) is 0.0034."""
    entries = case1.compare(runs["RC"], runs["CT"])
    text = case1.markdown(entries, runs, case1.THESIS_GAINS)
    row = next(line for line in text.splitlines() if line.startswith("| 0, 0.01 |"))
    assert row.split(" | ")[6] == "0.0054 / 0.0034 swap"  # int_0-60|e| CT
    assert "the printed value is ours for row (0.01, 0), 0.0054" in text


def euler_steady_error(kp: float, kd: float, sample_time: float, amplitude: float = 0.3,
                       frequency: float = 1.0) -> float:
    """int_17^60 |e| dt of forward Euler's CT loop in steady state, in closed form: with
    x1' = x2, x2' = u by Euler, X1 = Ts^2 / (z - 1)^2 U, and u = r'' + KD (r' - x2) + KP (r - x1),
    the sinusoid r = a sin(w t) leaves e = r - x1 of amplitude a |1 - (KP + j w KD - w^2) /
    ((z - 1)^2 / Ts^2 + KD (z - 1) / Ts + KP)| at z = exp(j w Ts); |sin| averages 2 / pi over
    the 43 periods (the offset's error is 0)."""
    w = 2.0 * math.pi * frequency
    z = cmath.exp(1j * w * sample_time)
    tracked = (kp + 1j * w * kd - w * w) / ((z - 1.0) ** 2 / sample_time ** 2 + kd * (z - 1.0) / sample_time + kp)
    return amplitude * abs(1.0 - tracked) * 43.0 * 2.0 / math.pi


def test_forward_euler_does_not_reproduce_the_ct_columns(runs):
    """Errata: Euler at 1 ms gives int_17^60 |e| = 0.032 for CT at d = 0, not 0.0000: the Euler
    loop's steady error in closed form (0.031945) to 0.1 %."""
    euler = runs["CT Euler"]
    assert ours(euler, (0.0, 0.0), "e", "17-60") == pytest.approx(0.0319, abs=5e-5)
    assert ours(euler, (0.0, 0.0), "e", "17-60") == pytest.approx(euler_steady_error(64.0, 16.0, 1e-3), rel=1e-3)
    assert at_printed_resolution(ours(euler, (0.0, 0.0), "u", "17-60"), "u") != 324.2
    assert ours(runs["CT"], (0.0, 0.0), "e", "0-60") < 1e-10


def test_reports_and_figures(runs, tmp_path):
    entries = case1.compare(runs["RC"], runs["CT"])
    text = case1.markdown(entries, runs, case1.THESIS_GAINS)
    assert ("53 of 56 entries are reproduced: 45 in their own row, 8 in the row the errata "
            "swap them with; 3 are not." in text) and text.count(" swap |") == 8
    stand_in = (case1.THESIS_GAINS, runs["RC"])
    side_by_side = case1.markdown(entries, runs, case1.THESIS_GAINS, stand_in)
    assert "## RC: the thesis' gains vs the LMI gains" in side_by_side
    case1.write_csv(tmp_path / "table1.csv", entries)
    with open(tmp_path / "table1.csv") as stream:
        lines = list(csv.DictReader(stream))
    assert len(lines) == 56 and [line["matches"] for line in lines].count("yes") == 45
    swapped = [line for line in lines if line["matches"] == "swap"]
    assert len(swapped) == 8 and all("the printed value is ours for row" in line["cause"]
                                     for line in swapped)
    first = next(line for line in swapped if (line["d0"], line["d1"], line["quantity"]) ==
                 ("0", "0.01", "e"))
    assert round(float(first["ours"]), 4) == 0.0034 and first["thesis"] == "0.0054"



def test_figures_show_the_runs_and_the_corrected_peak(runs, tmp_path, monkeypatch):
    """Figs. 9-11 plot the runs' own q, r, e and u of the figure row (0-60 s and the zoom), each
    PNG the figure's; Fig. 6's magnitudes are 20 log10 |1 / (1 - e^(-j w L) F)| computed here,
    and the delay correction (eq. 139) is what it claims: the corrected element's first
    resonance sits at 1 / L_Ref = 1 Hz (to the plot's 0.0012 Hz grid), the uncorrected filtered
    one's below it (at 1 / (L + 1 / wc))."""
    drawn = Drawn(monkeypatch, case1)
    rc, ct = runs["RC"], runs["CT"]
    paths = case1.figures(tmp_path, rc, ct)
    assert [path.name for path in paths] == ["fig6_repetitive_bode.png", "fig9_position.png", "fig10_error.png",
                                              "fig11_control.png"]
    i, j = rc.rows.index(case1.FIGURE_ROW), ct.rows.index(case1.FIGURE_ROW)
    expected = {"fig9_position.png": {"RC": rc.q[:, i], "CT": ct.q[:, j], "reference": rc.r},
                "fig10_error.png": {"RC": rc.e[:, i], "CT": ct.e[:, j]},
                "fig11_control.png": {"RC": rc.u[:, i], "CT": ct.u[:, j]}}
    for name, signals in expected.items():
        full, zoom = drawn[name].axes[:2]
        drawn_full, drawn_zoom = curves(full), curves(zoom)
        assert set(drawn_full) == set(drawn_zoom) == set(signals), name
        for label, values in signals.items():
            np.testing.assert_array_equal(drawn_full[label][0], rc.t)
            np.testing.assert_array_equal(drawn_full[label][1], values)
            window = drawn_zoom[label][0]
            assert window[0] >= 57.0 - 1e-9 and window[-1] <= 60.0 + 1e-9 and len(window) > 100
            np.testing.assert_array_equal(drawn_zoom[label][1], values[np.isin(rc.t, window)])
    magnitude = curves(drawn["fig6_repetitive_bode.png"].axes[0])
    period, cutoff = 1.0, 8.0 * math.pi
    peaks = {}
    for label, (hertz, decibels) in magnitude.items():
        s = 2j * np.pi * hertz
        # eq. 139 solved here: the filter's phase lag atan(w0 / wc) taken off the delay at w0 = 2 pi / L
        delay = (2.0 * math.pi - math.atan(2.0 * math.pi / cutoff)) / (2.0 * math.pi) if label.startswith(
            "corrected") else period
        element = np.exp(-s * delay) * (1.0 if label.startswith("ideal") else cutoff / (s + cutoff))
        np.testing.assert_allclose(decibels, 20.0 * np.log10(np.abs(1.0 / (1.0 - element))), rtol=1e-12, atol=1e-12)
        first = hertz < 1.5
        peaks[label.split(" ")[0]] = hertz[first][np.argmax(decibels[first])]
    step = hertz[1] - hertz[0]
    assert abs(peaks["corrected"] - 1.0 / period) <= step
    assert peaks["filtered"] == pytest.approx(1.0 / (period + 1.0 / cutoff), abs=0.01)


def test_cli_options():
    parser = argparse.ArgumentParser()
    case1.configure(parser)
    arguments = parser.parse_args([])
    assert arguments.gains == "thesis" and str(arguments.out) == "results/case1"
    assert not arguments.no_baselines and parser.parse_args(["--no-baselines"]).no_baselines
    assert parser.parse_args(["--gains", "as-built"]).gains == "as-built"
    with pytest.raises(SystemExit):
        parser.parse_args(["--gains", "matlab"])


@pytest.mark.slow
def test_continuous_simulation_is_converged():
    """Halving the RK4 step changes no entry by more than 1e-6 (e) / 1e-3 (u): two orders of
    magnitude below the printed resolution."""
    coarse = case1.run_computed_torque()
    fine = case1.simulate_continuous(case1.ComputedTorque.from_settling_time(), step=5e-4)
    for key in coarse.integrals:
        tolerance = 1e-6 if key[0] == "e" else 1e-3
        np.testing.assert_allclose(fine.integrals[key], coarse.integrals[key], rtol=0,
                                   atol=tolerance)


@pytest.mark.slow
def test_cli_end_to_end(tmp_path):
    assert case1.main(argparse.Namespace(gains="thesis", out=tmp_path, no_baselines=False)) == 0
    assert {path.name for path in tmp_path.iterdir()} >= {
        "table1.md", "table1.csv", "fig6_repetitive_bode.png", "fig9_position.png",
        "fig10_error.png", "fig11_control.png", "baselines.md", "baselines.csv"}


def test_lmi_gains_run(runs):
    """--gains lmi: the LMI design's gains (wamrc.design.lmi) in the same Case-1 simulation."""
    gains, run = case1.run_repetitive_lmi()
    assert gains.krc > 0.0 and gains.kp < 0.0 and gains.kd < 0.0
    steady = run.integrals[("e", "17-60")]
    assert np.all(np.isfinite(steady)) and np.all(steady < runs["RC"].integrals[("e", "17-60")])


def test_absolute_integral_is_the_left_riemann_sum_over_the_window():
    """The tables' int |x| dt (wamrc.experiments.metrics): Ts sum |x_k| from sample round(start / Ts) on,
    exact for an input held between samples."""
    from wamrc.experiments.metrics import absolute_integral, format_metric

    samples = np.array([[1.0, -4.0], [-2.0, 0.5], [3.0, -1.0]])
    np.testing.assert_array_equal(absolute_integral(samples, 0.5), [3.0, 2.75])
    np.testing.assert_array_equal(absolute_integral(samples, 0.5, start=0.5), [2.5, 0.75])
    assert (format_metric(0.00284, "e"), format_metric(324.2124, "u")) == ("0.0028", "324.21")


# ---------------------------------------------------------------- baselines, the loop as built

@pytest.fixture(scope="module")
def designs() -> dict[str, case1.RepetitiveGains]:
    return case1.baseline_designs()


def test_as_built_design_stays_bounded_with_a_quantised_encoder(designs):
    """The as-built design's gains in 60 s runs of the loop as built (the WAM's joint-2
    encoder, differenced velocity, one sample of latency) at 1 kHz and 500 Hz, every friction
    row: bounded (|e| <= 1e-3 rad throughout; measured 5.3e-4, 2.5e-4 after 17 s, ~5 encoder
    steps), and below the thesis' gains' steady-state error in the same loop. The LMI gains,
    whose certificate fails at 500 Hz (spectral radius 1.33), diverge there."""
    d0, d1 = case1._coefficients(case1.ROWS)
    n = len(d0)
    for sensing in case1.SENSINGS[1:]:
        both = case1._SideBySide([case1.RepetitiveController(designs[name], n, sample_time=sensing.sample_time)
                                  for name in ("as-built design", "thesis gains")], [n, n])
        run = case1.simulate_digital(both, sensing, np.tile(d0, 2), np.tile(d1, 2))
        assert np.all(np.isnan(run.diverged)) and np.abs(run.e[:, :n]).max() < 1e-3
        steady = run.metrics()["e_17"]
        assert np.all(steady[:n] < steady[n:])
    lmi = case1.simulate_digital(case1.RepetitiveController(designs["LMI gains"], 1, sample_time=2e-3),
                                 case1.SENSINGS[2], [0.0], [0.0], horizon=5.0)
    assert 0.5 < lmi.diverged[0] < 5.0


def test_baseline_tables_separate_stiffness_from_the_repetitive_element(designs, tmp_path):
    """Every RC comes with its PD part (Kbar3 = 0) and CT at its stiffness (KP = -Kbar1,
    KD = -Kbar2, with r''), the thesis' CT 64/16 last, in every sensing's table and in the CSV
    (a 20 s horizon here; `python -m wamrc case1` runs 60 s)."""
    baselines = case1.baseline_controllers(designs)
    assert [b.name.split(",")[0] for b in baselines] == ["RC", "PD part of RC", "CT at the stiffness of RC"] * 3 + ["CT"]
    thesis_pd, thesis_ct = baselines[1], baselines[2]
    assert (thesis_pd.gains.kp, thesis_pd.gains.kd, thesis_pd.gains.krc) == (-11280.0, -303.0, 0.0)
    assert (thesis_ct.kp, thesis_ct.kd) == (11280.0, 303.0)
    results = {s.name: case1.run_baselines(baselines, s, horizon=20.0) for s in case1.SENSINGS}
    text = case1.baselines_markdown(baselines, results)
    for sensing in case1.SENSINGS:
        assert f"## {sensing.name} (Ts = {sensing.sample_time * 1e3:g} ms)" in text
    for baseline in baselines:
        assert text.count(f"| {baseline.name} | ") == len(case1.SENSINGS) * len(case1.ROWS)
    assert "∫0-60 abs(u - r'')" in text and "RMS u > 50 Hz" in text
    case1.write_baselines_csv(tmp_path / "baselines.csv", baselines, results)
    with open(tmp_path / "baselines.csv") as stream:
        lines = list(csv.DictReader(stream))
    assert len(lines) == len(case1.SENSINGS) * len(baselines) * len(case1.ROWS)
    diverged = {(line["sensing"], line["group"]) for line in lines if line["diverged_at_s"]}
    assert diverged == {("as built, 500 Hz", "LMI gains")}  # radius 1.23-1.33 there
    ideal = results["ideal"]
    # ideal sensing: CT at the thesis RC's stiffness tracks better than the RC itself
    assert np.all(ideal["e_17"][2] < ideal["e_17"][0])
    # and the repetitive element improves on its own PD part in every row (60 s: 12x)
    for name in ("ideal", "as built, 1 kHz", "as built, 500 Hz"):
        assert np.all(results[name]["e_17"][0] < results[name]["e_17"][1])


def test_feedback_effort_and_high_frequency_rms():
    """int |u - r''| and the RMS above 50 Hz (Parseval on the DFT), against closed forms."""
    from wamrc.experiments.metrics import feedback_effort, high_frequency_rms

    ts = 1e-3
    t = np.arange(60_000) * ts
    u = np.stack([np.sin(2 * np.pi * 3 * t) + 0.5 * np.sin(2 * np.pi * 120 * t),
                  2.0 * np.cos(2 * np.pi * 499 * t) + 1.0], axis=1)
    np.testing.assert_allclose(high_frequency_rms(u, ts), [0.5 / math.sqrt(2), 2 / math.sqrt(2)],
                               rtol=1e-9)
    assert high_frequency_rms(u[:, 0], ts, cutoff=2.0) == pytest.approx(
        math.sqrt(1.25 / 2), rel=1e-9)
    rdd = u[:, :1] - 0.5 * np.sin(2 * np.pi * t)[:, None]  # u - r'' = 0.5 sin(2 pi t)
    np.testing.assert_allclose(feedback_effort(u[:, :1], rdd, ts), 0.5 * 2 / math.pi * 60, rtol=1e-5)
