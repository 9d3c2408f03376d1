"""Property-based test of the runtime's file formats (hypothesis): mutated experiment files, payloads,
sweep files, CSV logs, excitation files and CSV references.

A mutation changes numbers (to NaN, inf, huge, tiny, negative, huge integers, or scales them by
10^k), replaces values by odd ones (strings with NUL or '../..', lists, tables, booleans),
deletes or adds keys, and damages the text (duplicated, deleted or truncated lines, a byte-order
mark, stray bytes). Every case must end, within CASE_SECONDS, in one of:

- experiments, payloads (`python -m wamrc run FILE --out OUT`) and sweeps (`python -m wamrc
  sweep FILE --runs 1 --out OUT`), in this process: exit 2 with exactly one
  `python -m wamrc CMD: error:` line and nothing written; or exit 0 or 3 (the run's verdict)
  with only `warning:` and `unbounded:` lines, everything written inside OUT;
- logs (wamrc.identification.log.read_log), excitations (load_excitation) and CSV references
  (the runner's resolve of an experiment that names them): the value, or the format's one-line
  error (LogError, ExcitationError, ExperimentError); a loaded excitation is also resolved as
  an experiment's reference.

Anything else (a traceback, a hang, another exit status, a second error line, a file outside
OUT) fails, and hypothesis shrinks the case. The rollouts' figures are not drawn (they cost
seconds each and are tested in test_runtime_inputs.py) and the rollout's size caps are lowered
(runner.MAX_SAMPLE_VALUES, MAX_PLANT_STEPS), so every case takes well under a second; the runs
are derandomised, so every run tries the same cases. (The odd strings name no shipped robot but
wam7, whose code is committed: another's would be generated on first use, which takes longer
than a case may.)
"""

from __future__ import annotations

import contextlib
import copy
import math
import tempfile
import tomllib
from pathlib import Path
from unittest import mock

import numpy as np
import tomli_w
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from tqdm import tqdm

import wamrc.experiments.outputs
import wamrc.experiments.sweep
from damage import damaged
from runtime_files import deadline, run_command, tree
from wamrc.experiments import runner
from wamrc.experiments.runner import resolve
from wamrc.experiments.schema import ExperimentError, parse_experiment
from wamrc.identification.excitation import ExcitationError, FourierExcitation, load_excitation
from wamrc.identification.log import LogError, log_text, read_log

CASE_SECONDS = 30
FUZZ = settings(derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, -1.0, 1e-320, 1e-300, 1e-12, 1e6, 1e50, -1e50, 1.1e50, 1e154, 1e300, 1e308, -1e308,
                     0.5, 2.0, 4096, 2 ** 31, 2 ** 63, -(2 ** 63)]),
    st.integers(min_value=-(10 ** 60), max_value=10 ** 60),
)
odd_strings = st.one_of(
    st.text(max_size=20),
    st.sampled_from(["", "../..", "/etc/x", "a\0b", "x" * 300, "rc", "ct", "thesis", "A", "B", "D3", "Euler", "RK4",
                     "float", "double", "wam7", "nan", "inf", "uniform", "normal", "as-built", "\ufeff"]),
)
values = st.recursive(st.one_of(numbers, odd_strings, st.booleans()),
                      lambda children: st.one_of(st.lists(children, max_size=7),
                                                 st.dictionaries(st.text(max_size=8), children, max_size=3)),
                      max_leaves=10)

JOINTS = [{"period": 1.0, "offset": offset, "amplitude": amplitude, "harmonics": [[1, 1.0, 0.0], [2, 0.3, 0.5]]}
          for offset, amplitude in zip((0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0), (0.1, 0.3, 0.1, 0.1, 0.1, 0.1, 0.1))]
EXPERIMENTS = (
    {"name": "thesis", "duration": 0.05, "reference": {"trajectory": "B"}, "controller": {"law": "rc"},
     "plant": {"integrator": "Euler", "timestep": 1e-4, "friction": [0.0, 0.0]}},
    {"name": "real", "duration": 0.05, "sample_time": 0.002, "reference": {"joint": JOINTS},
     "controller": {"law": ["rc", "ct", "rc", "ct", "rc", "ct", "rc"], "gains": {"ct_kp": 100.0, "rc_kp": -5000.0},
                    "cutoff": 60.0, "anti_windup": True},
     "imperfections": {"encoder_counts": 4096, "velocity_cutoff": 100.0, "position_noise": 1e-5,
                       "saturation": True, "actuator_delay": 1, "jitter": 2e-4, "missed_steps": 0.01,
                       "link_scale": [1.1] * 7, "period_mismatch": 0.01, "seed": 3,
                       "payload": {"mass": 0.5, "com": [0.0, 0.0, 0.05], "inertia": [1e-3, 1e-3, 1e-3, 0, 0, 0]}}},
)
PAYLOAD = {"mass": 1.0, "com": [0.0, 0.0, 0.05], "inertia": [2e-3, 2e-3, 1e-3, 1e-4, 0.0, 0.0]}
SWEEP = {"experiment": "thesis_B_rc", "duration": 0.05, "imperfections": {"encoder_counts": 4096},
         "controller": [{"name": "CT", "law": "ct"}, {"name": "RC thesis", "law": "rc", "gains": "thesis"}],
         "sample": {"parameter_scale": {"uniform": [0.7, 1.3]}, "payload.mass": {"uniform": [0.0, 1.0]},
                    "period_mismatch": {"normal": [0.0, 0.01]}, "position_noise": {"uniform": [0.0, 1e-4]}}}
EXCITATION = FourierExcitation("wam7", 1.0, (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0), ((0.2, 0.1),) * 7, ((0.1, -0.1),) * 7,
                               velocity_bound=(1.5,) * 7, acceleration_bound=(6.0,) * 7).to_toml("fuzz")


def tables(document) -> list:
    """Every table (dict) and array (list) of a TOML document, depth first."""
    found, stack = [], [document]
    while stack:
        item = stack.pop()
        if isinstance(item, (dict, list)):
            found.append(item)
            stack.extend(item.values() if isinstance(item, dict) else item)
    return found


@st.composite
def mutation(draw, document: dict) -> None:
    """One random change to `document`, in place; most change a number, so that many cases reach
    the rollout."""
    containers = tables(document)
    leaves = [(c, k) for c in containers for k in (c if isinstance(c, dict) else range(len(c)))
              if isinstance(c[k], (int, float)) and not isinstance(c[k], bool)]
    kind = draw(st.sampled_from(["number"] * 8 + ["replace", "delete", "extra key", "odd string", "resize"]))
    container = draw(st.sampled_from(containers))
    keys = list(container) if isinstance(container, dict) else list(range(len(container)))
    if kind == "number" and leaves:
        target, key = draw(st.sampled_from(leaves))
        target[key] = draw(numbers) if draw(st.booleans()) else float(target[key]) * 10.0 ** draw(st.integers(-30, 30))
    elif kind == "replace" and keys:
        container[draw(st.sampled_from(keys))] = draw(values)
    elif kind == "odd string" and keys:
        container[draw(st.sampled_from(keys))] = draw(odd_strings)
    elif kind == "delete" and keys:
        container.pop(draw(st.sampled_from(keys)))
    elif kind == "extra key" and isinstance(container, dict):
        container[draw(st.text(min_size=1, max_size=10))] = draw(values)
    elif kind == "resize" and isinstance(container, list):
        del container[draw(st.integers(0, len(container))):]
        container.extend(draw(st.lists(numbers, max_size=2)))


@st.composite
def toml_files(draw, documents: tuple[dict, ...], mutations: tuple[int, int] = (1, 3), where=None) -> bytes:
    """A mutated TOML document (of `where(document)`, default the whole document), as bytes."""
    document = copy.deepcopy(draw(st.sampled_from(documents)))
    for _ in range(draw(st.integers(*mutations))):
        draw(mutation(where(document) if where else document))
    try:
        text = tomli_w.dumps(document).encode()
    except (TypeError, ValueError):  # a value TOML cannot hold (NUL in a key, ...): the document as it was
        text = tomli_w.dumps(draw(st.sampled_from(documents))).encode()
    return draw(damaged(text))


@contextlib.contextmanager
def small_rollouts():
    """No figures, no progress bar (on stderr after a second), and rollouts of at most 20,000
    sample values and 200,000 plant steps."""
    with mock.patch.object(wamrc.experiments.outputs, "plot_rollout", lambda *args, **kwargs: []), \
            mock.patch.object(wamrc.experiments.sweep, "_figures", lambda *args, **kwargs: None), \
            mock.patch.object(wamrc.experiments.sweep, "progress_bar", lambda total, label: tqdm(disable=True)), \
            mock.patch.object(runner, "MAX_SAMPLE_VALUES", 20_000), mock.patch.object(runner, "MAX_PLANT_STEPS", 200_000):
        yield


def check_command(command: str, content: bytes, *arguments: str) -> None:
    """`python -m wamrc COMMAND FILE --out OUT ARGUMENTS` on `content` (module docstring)."""
    with tempfile.TemporaryDirectory(prefix="fuzz-") as scratch:
        path, out = Path(scratch) / "file.toml", Path(scratch) / "out"
        path.write_bytes(content)
        with small_rollouts(), deadline(CASE_SECONDS):
            status, stdout, stderr = run_command(command, path, "--out", out, *arguments)
        lines = stderr.splitlines()
        event(f"exit {status}")
        written = tree(Path(scratch)) - {"file.toml"}
        if status == 2:
            assert len(lines) == 1 and lines[0].startswith(f"python -m wamrc {command}: error: "), stderr
            assert not written, written
            return
        assert status in (0, 3), (status, stderr)
        assert all(line.startswith((f"python -m wamrc {command}: warning: ", f"python -m wamrc {command}: unbounded: "))
                   for line in lines), stderr
        assert all(name == "out" or name.startswith("out/") for name in written), written


def check_value(function, error_type: type[Exception]):
    """function() within CASE_SECONDS: its value, or None after a one-line `error_type`."""
    with deadline(CASE_SECONDS):
        try:
            value = function()
        except error_type as error:
            assert "\n" not in str(error), str(error)
            event("refused")
            return None
    event("accepted")
    return value


@settings(FUZZ, max_examples=30)
@given(toml_files(EXPERIMENTS))
def test_experiment_files(content):
    check_command("run", content)


@settings(FUZZ, max_examples=20)
@given(toml_files(({**EXPERIMENTS[0], "imperfections": {"payload": PAYLOAD}},), (1, 4),
                  where=lambda document: document["imperfections"]))
def test_payloads(content):
    check_command("run", content)


@settings(FUZZ, max_examples=20)
@given(toml_files((SWEEP,)))
def test_sweep_files(content):
    check_command("sweep", content, "--runs", "1", "--scheduler", "serial")


LOG_TEXT = log_text(np.arange(6) * 1e-3, np.linspace(0.0, 0.1, 12).reshape(6, 2), np.ones((6, 2)),
                    np.zeros((6, 2)), comments=("fuzz",))


@st.composite
def logs(draw) -> bytes:
    """The log's text with cells, header names or lines changed, then damaged."""
    lines = LOG_TEXT.splitlines()
    for _ in range(draw(st.integers(1, 3))):
        k = draw(st.integers(1, len(lines) - 1))
        cells = lines[k].split(",")
        column = draw(st.integers(0, len(cells) - 1))
        cells[column] = draw(st.one_of(st.sampled_from(["q999999999", "tau0", "qd1", "t", "q1", "1e400", "nan", "-inf",
                                                        "1_000", " 7 ", "", "0x10", "1e-320"]),
                                       numbers.map(repr), st.text(max_size=6)))
        lines[k] = ",".join(cells)
    return draw(damaged(("\n".join(lines) + "\n").encode("utf-8", "surrogatepass")))


@settings(FUZZ, max_examples=60)
@given(logs())
def test_csv_logs(content):
    with tempfile.TemporaryDirectory(prefix="fuzz-") as scratch:
        path = Path(scratch) / "run.csv"
        path.write_bytes(content)
        log = check_value(lambda: read_log(path), LogError)
        if log is not None:
            assert np.isfinite(log.q).all() and np.all(np.diff(log.t) > 0)


def resolve_reference(folder: Path, reference: dict):
    """The runner's resolve of a 0.05 s WAM experiment with `reference`."""
    document = {"duration": 0.05, "reference": reference, "controller": {"law": "ct"}}
    return resolve(parse_experiment(document, folder / "experiment.toml"))


@settings(FUZZ, max_examples=40)
@given(toml_files((tomllib.loads(EXCITATION),)))
def test_excitation_files(content):
    with tempfile.TemporaryDirectory(prefix="fuzz-") as scratch:
        path = Path(scratch) / "exc.toml"
        path.write_bytes(content)
        if check_value(lambda: load_excitation(path), ExcitationError) is not None:
            check_value(lambda: resolve_reference(Path(scratch), {"excitation": "exc.toml"}), ExperimentError)


@st.composite
def csv_references(draw) -> bytes:
    """One period of the WAM (t, 7 joints) with rows, cells or the row count changed, then damaged."""
    rows = draw(st.integers(0, 6))
    t = np.arange(rows) / max(rows, 1)
    table = [["t"] + [f"q{j}" for j in range(1, 8)]] + [[repr(x)] + [repr(0.1 * np.sin(2 * math.pi * x))] * 7
                                                          for x in t]
    for _ in range(draw(st.integers(0, 3))):
        if len(table) > 1:
            row = draw(st.integers(0, len(table) - 1))
            table[row][draw(st.integers(0, 7))] = draw(st.one_of(numbers.map(repr), st.text(max_size=5)))
    return draw(damaged(("\n".join(",".join(row) for row in table) + "\n").encode("utf-8", "surrogatepass")))


@settings(FUZZ, max_examples=40)
@given(csv_references(), st.sampled_from([1.0, 0.5, 1e-300, 1e300]))
def test_csv_references(content, period):
    with tempfile.TemporaryDirectory(prefix="fuzz-") as scratch:
        (Path(scratch) / "task.csv").write_bytes(content)
        check_value(lambda: resolve_reference(Path(scratch), {"csv": "task.csv", "period": period}), ExperimentError)
