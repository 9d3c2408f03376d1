"""Property-based test of `python -m gen` on mutated robot files (hypothesis).

A mutation of a valid robot file (deleted keys, wrong types, NaN/inf, huge and tiny numbers,
odd strings, extra keys, empty and duplicated tables, lists of the wrong length, and text-level
damage: duplicated, deleted or truncated lines, a byte-order mark, stray bytes) must give, for
every case, one of two outcomes:

- exit 0, only `warning:` lines on stderr, and a complete output folder whose CasADi functions
  (reloaded from the .casadi files) equal Pinocchio's crba, nonLinearEffects and rnea of the
  same robot file at two random states; or
- exit 2, exactly one `error:` line on stderr, nothing on stdout and nothing written.

Anything else (a traceback, another exit status, a half-written folder) fails the test, and
hypothesis shrinks the case to a minimal robot file. The default run draws DEFAULT_CASES cases
from small robots (about a minute on one core); `pytest -m slow` draws SLOW_CASES, from the WAM
too. Both are derandomised: every run tries the same cases. `--hypothesis-show-statistics`
reports how many cases generated (exit 0, with or without warnings) and how many were refused.
"""

from __future__ import annotations

import contextlib
import io
import math
import tempfile
import tomllib
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pinocchio_reference as ref
from damage import damaged
import pytest
import tomli_w
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from gen.__main__ import main
from gen.emit import file_names
from gen.robot import ROBOTS_DIR, load, principal_moments

DEFAULT_CASES = 800
SLOW_CASES = 5000
RELATIVE = 1e-10
TEST_ROBOTS = Path(__file__).parent / "robots"
SMALL_BASES = (ROBOTS_DIR / "planar2.toml", TEST_ROBOTS / "idealised" / "scara_idealised.toml",
               TEST_ROBOTS / "prismatic_standard.toml")
ALL_BASES = SMALL_BASES + (ROBOTS_DIR / "wam7.toml",)
TOP_KEYS = ("name", "convention", "gravity", "link")
LINK_KEYS = ("joint", "a", "alpha", "d", "theta", "mass", "com", "inertia", "transmission", "limits", "effort",
             "rotor_inertia")

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-320, 5e-324, 1e-300, 1e-12, 1e12, 1e50, -1e50, 1.0000000000000002e50, 1e154,
                     1e200, 1e308, -1e308, math.pi / 2]),
    st.integers(min_value=-(10 ** 60), max_value=10 ** 60),
)
odd_strings = st.one_of(
    st.text(max_size=30),
    st.sampled_from(["", "pi", "-pi/2", "pi/0", "-pi/000", "3*pi/4", "2 * pi / 3", "pi/1000000000", "1e999", "nan",
                     "revolute", "prismatic", "standard", "modified", "a" * 300, "x\ny", "\ufeff", "pi/2\n"]),
)
values = st.recursive(
    st.one_of(numbers, odd_strings, st.booleans()),
    lambda children: st.one_of(st.lists(children, max_size=7), st.dictionaries(st.text(max_size=8), children,
                                                                                 max_size=3)),
    max_leaves=12,
)


def numeric_leaves(data: dict) -> list[tuple[object, object]]:
    """(container, key) of every number in the robot file, key an index for list items."""
    links = data["link"] if isinstance(data.get("link"), list) else []
    tables = [data] + [link for link in links if isinstance(link, dict)]
    leaves = []
    for table in tables:
        for key, value in table.items():
            items = list(enumerate(value)) if isinstance(value, list) else [(key, value)]
            container = value if isinstance(value, list) else table
            leaves += [(container, k) for k, item in items
                       if isinstance(item, (int, float)) and not isinstance(item, bool)]
    return leaves


@st.composite
def mutation(draw, data: dict) -> None:
    """Apply one random change to the parsed robot file `data`, in place. Half of them change
    a number (to NaN, inf, a huge or tiny one, or scaled by 10^k), so that most cases reach the
    model and the output; the others break the structure."""
    links = data["link"] if isinstance(data.get("link"), list) else []
    kind = draw(st.sampled_from(["number"] * 16 + ["angle"] * 2 + [
        "delete", "replace", "extra key", "resize list", "empty table", "duplicate table", "drop table",
        "links as a table"]))
    tables = [data] + [link for link in links if isinstance(link, dict)]
    table = draw(st.sampled_from(tables))
    key = draw(st.sampled_from(TOP_KEYS if table is data else LINK_KEYS))
    leaves = numeric_leaves(data)
    if kind == "number" and leaves:
        container, k = draw(st.sampled_from(leaves))
        if draw(st.booleans()):
            container[k] = draw(numbers)
        else:
            container[k] = float(container[k]) * 10.0 ** draw(st.integers(-320, 308))
    elif kind == "angle" and table is not data:
        table[draw(st.sampled_from(["alpha", "theta"]))] = draw(odd_strings)
    elif kind == "delete":
        table.pop(key, None)
    elif kind == "replace":
        table[key] = draw(values)
    elif kind == "extra key":
        table[draw(st.text(min_size=1, max_size=10))] = draw(values)
    elif kind == "resize list" and isinstance(table.get(key), list):
        table[key] = table[key][:draw(st.integers(0, 8))] + draw(st.lists(numbers, max_size=2))
    elif kind == "empty table" and links:
        links.insert(draw(st.integers(0, len(links))), {})
    elif kind == "duplicate table" and links:
        links.insert(draw(st.integers(0, len(links))), dict(draw(st.sampled_from(links))))
    elif kind == "drop table" and len(links) > 1:
        links.pop(draw(st.integers(0, len(links) - 1)))
    elif kind == "links as a table" and links:
        data["link"] = links[0]


@st.composite
def robot_files(draw, bases: tuple[Path, ...]) -> bytes:
    """The bytes of a mutated robot file."""
    data = tomllib.loads(draw(st.sampled_from(bases)).read_text())
    for _ in range(draw(st.integers(1, 2))):
        draw(mutation(data))
    return draw(damaged(tomli_w.dumps(data).encode()))


def check_generate(content: bytes) -> None:
    """Run `python -m gen` (in process) on `content` and check the outcome (module docstring)."""
    with tempfile.TemporaryDirectory(prefix="fuzz-") as scratch:
        path, out = Path(scratch) / "robot.toml", Path(scratch) / "out"
        path.write_bytes(content)
        stdout, stderr = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            status = main([str(path), "--out", str(out)])
        errors = stderr.getvalue().splitlines()
        event(f"exit {status}" + (" with warnings" if status == 0 and errors else ""))
        if status == 2:
            assert len(errors) == 1 and errors[0].startswith(f"error: {path}: "), stderr.getvalue()
            assert stdout.getvalue() == "" and not out.exists()
            return
        assert status == 0, (status, stderr.getvalue())
        assert all(line.startswith(f"warning: {path}: ") for line in errors), stderr.getvalue()
        robot = load(path)
        folder = out / robot.name
        assert sorted(p.name for p in out.iterdir()) == [robot.name]
        assert sorted(p.name for p in folder.iterdir()) == sorted(file_names(robot.name))
        assert_equals_pinocchio(robot, folder)


def assert_equals_pinocchio(robot, folder: Path) -> None:
    """The reloaded .casadi functions equal Pinocchio's model of the same robot file (built by
    tests/pinocchio_reference.py) at two seeded random states, to RELATIVE of the size of the
    terms the quantities are sums of (`term_sizes`). Mutated files put values of very
    different sizes side by side (an inertia of 3e7 about an axis no joint turns, next to
    M ~ 1), where any floating-point evaluation, Pinocchio's included, is only accurate
    relative to those terms; a wrong frame, sign or parameter gives errors of their order."""
    functions = {quantity: ca.Function.load(str(folder / f"{robot.name}_{quantity}.casadi"))
                 for quantity in ("mass_matrix", "coriolis", "gravity", "inverse_dynamics")}
    model = ref.model_from_robot(robot)
    data = model.createData()
    rng = np.random.default_rng(0)
    for _ in range(2):
        q, qd, qdd = (rng.uniform(-1.0, 1.0, robot.ndof) for _ in range(3))
        gravity = pin.computeGeneralizedGravity(model, data, q).copy()
        upper = pin.crba(model, data, q).copy()
        reference = {
            "mass_matrix": np.triu(upper) + np.triu(upper, 1).T,
            "coriolis": pin.nonLinearEffects(model, data, q, qd) - gravity,
            "gravity": gravity,
            "inverse_dynamics": pin.rnea(model, data, q, qd, qdd).copy(),
        }
        ours = {
            "mass_matrix": np.array(functions["mass_matrix"](q)),
            "coriolis": np.array(functions["coriolis"](q, qd)).ravel(),
            "gravity": np.array(functions["gravity"](q)).ravel(),
            "inverse_dynamics": np.array(functions["inverse_dynamics"](q, qd, qdd)).ravel(),
        }
        inertia, weight = term_sizes(robot, q)
        rates = np.abs(qd).max() ** 2 + np.abs(qdd).max()
        torques = inertia * rates + weight  # also V's: the reference V is a difference, nle - G
        scales = {"mass_matrix": inertia, "coriolis": torques, "gravity": weight, "inverse_dynamics": torques}
        for quantity, expected in reference.items():
            error = np.abs(ours[quantity] - expected).max()
            assert error <= RELATIVE * scales[quantity], (quantity, error, scales[quantity])


def term_sizes(robot, q: np.ndarray) -> tuple[float, float]:
    """Bounds of the terms M and G are sums of, at q: every link's largest principal moment
    plus m (1 + R)^2 (covering m R^2 and, for prismatic joints, m), and |g| m R, with R a
    length no point of the robot exceeds (DH lengths, prismatic joint values, farthest COM)."""
    reach = (sum(abs(link.a) + abs(link.d) for link in robot.links)
             + sum(abs(value) for link, value in zip(robot.links, q) if not link.revolute)
             + max(math.hypot(*link.com) for link in robot.links))
    inertia = sum(max(principal_moments(link.inertia)[2], 0.0) + link.mass * (1.0 + reach) ** 2
                  for link in robot.links)
    weight = math.hypot(*robot.gravity) * sum(link.mass for link in robot.links) * reach
    return inertia, weight


FUZZ = dict(deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])


@settings(max_examples=DEFAULT_CASES, **FUZZ)
@given(robot_files(SMALL_BASES))
def test_mutated_robot_files_generate_or_give_one_error_line(content):
    check_generate(content)


@pytest.mark.slow
@settings(max_examples=SLOW_CASES, **FUZZ)
@given(robot_files(ALL_BASES))
def test_many_mutated_robot_files_generate_or_give_one_error_line(content):
    check_generate(content)
