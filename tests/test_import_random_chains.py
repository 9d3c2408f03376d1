"""Property tests: random serial chains written as URDF convert exactly (issue 24's proof).

Hypothesis draws chains of 1-4 revolute, continuous and prismatic joints with random joint
origins (positions with exact zeros, rpy with multiples of pi/2 and arbitrary angles), axes along
+-x, +-y, +-z or arbitrary directions (so consecutive axes are parallel, intersecting, skew,
coincident), fixed joints with their own links in between and after the tip, links with and
without inertia, in both DH conventions. Each converted robot's M, V, G and tau (gen.model's
CasADi Functions) equal Pinocchio's, built by its own URDF parser from the same text
(tests/import_reference.py), to RELATIVE at random states.

A second property mutates a valid URDF (attributes replaced by hostile values, elements dropped
or duplicated, the text cut): conversion either succeeds or raises RobotFileError with a
one-line message; nothing else escapes.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from import_reference import pinocchio_chain, pinocchio_chain_values
from test_against_pinocchio import casadi_values, random_states
from test_import_cli import SOURCES
from test_import_example_robots import assert_agree

from gen.importer import ImportOptions, convert
from gen.model import build_model
from gen.robot import RobotFileError

CHAINS = 12
SLOW_CHAINS = 300
MUTATIONS = 300
PROPERTY = dict(deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])

right_angles = st.sampled_from([0.0, math.pi / 2, -math.pi / 2, math.pi])
angles = st.one_of(right_angles, st.floats(-math.pi, math.pi, allow_nan=False))
# Lengths are 0 or at least 1e-9 m: a COM 1e-45 m off the axis is written as 0 (round-off, see
# gen.importer.robot_file), and the G it gives, 1e-44 N m, has no relative accuracy to test.
coordinates = st.one_of(st.just(0.0), st.sampled_from([0.1, -0.25]),
                        st.floats(-0.5, 0.5, allow_nan=False).filter(lambda x: abs(x) >= 1e-9))
unit_axes = st.sampled_from(["1 0 0", "0 1 0", "0 0 1", "-1 0 0", "0 -1 0", "0 0 -1"])
arbitrary_axes = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1).map(
    lambda v: " ".join(repr(c) for c in v))


@st.composite
def origins(draw) -> str:
    xyz = " ".join(repr(draw(coordinates)) for _ in range(3))
    rpy = " ".join(repr(draw(angles)) for _ in range(3))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


@st.composite
def inertials(draw) -> str:
    if draw(st.booleans()) and draw(st.booleans()):
        return ""
    mass = draw(st.floats(0.1, 5.0))
    moments = sorted(draw(st.floats(0.001, 0.1)) for _ in range(3))
    moments[2] = min(moments[2], moments[0] + moments[1])  # the triangle inequality
    rpy = " ".join(repr(draw(angles)) for _ in range(3))
    com = " ".join(repr(draw(coordinates)) for _ in range(3))
    ixx, iyy, izz = moments
    return (f'<inertial><origin xyz="{com}" rpy="{rpy}"/><mass value="{mass!r}"/>'
            f'<inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" izz="{izz!r}"/></inertial>')


@st.composite
def chains(draw) -> tuple[str, int]:
    """A URDF of a serial chain and its number of moving joints."""
    links, joints = ['<link name="l0"/>'], []
    moving = draw(st.integers(1, 4))
    count = 0
    parent = "l0"
    kinds = []
    for i in range(moving):
        kinds.append(draw(st.sampled_from(["revolute", "revolute", "continuous", "prismatic"])))
        for fixed in range(draw(st.integers(0, 1))):
            count += 1
            links.append(f'<link name="l{count}">{draw(inertials())}</link>')
            joints.append(f'<joint name="f{count}" type="fixed"><parent link="{parent}"/><child link="l{count}"/>'
                          f'{draw(origins())}</joint>')
            parent = f"l{count}"
        count += 1
        axis = draw(st.one_of(unit_axes, arbitrary_axes))
        limit = '<limit lower="-2" upper="2" effort="10" velocity="1"/>' if kinds[-1] != "continuous" else ""
        links.append(f'<link name="l{count}">{draw(inertials())}</link>')
        joints.append(f'<joint name="j{i + 1}" type="{kinds[-1]}"><parent link="{parent}"/><child link="l{count}"/>'
                      f'{draw(origins())}<axis xyz="{axis}"/>{limit}</joint>')
        parent = f"l{count}"
    last_body = len(links) - 1  # the last moving joint's link, and the tool if there is one
    if draw(st.booleans()):  # a tool after the tip
        count += 1
        links.append(f'<link name="l{count}">{draw(inertials())}</link>')
        joints.append(f'<joint name="tool" type="fixed"><parent link="{parent}"/><child link="l{count}"/>'
                      f'{draw(origins())}</joint>')
    if "<mass" not in "".join(links[last_body:]):  # the last joint moves a link with an inertial
        links[-1] = links[-1].replace("</link>", '<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" '
                                                 'iyy="0.02" iyz="0" izz="0.02"/></inertial></link>')
    return '<robot name="random">' + "".join(links + joints) + "</robot>", moving


@settings(max_examples=CHAINS, **PROPERTY)
@given(chains(), st.sampled_from(["modified", "standard"]))
def test_random_chains_equal_pinocchio(tmp_path_factory, chain, convention):
    check_chain(tmp_path_factory, chain, convention)


@pytest.mark.slow
@settings(max_examples=SLOW_CHAINS, **PROPERTY)
@given(chains(), st.sampled_from(["modified", "standard"]))
def test_many_random_chains_equal_pinocchio(tmp_path_factory, chain, convention):
    check_chain(tmp_path_factory, chain, convention)


def check_chain(tmp_path_factory, chain: tuple[str, int], convention: str) -> None:
    text, moving = chain
    urdf = tmp_path_factory.mktemp("chain") / "random.urdf"
    urdf.write_text(text)
    conversion = convert(urdf, ImportOptions(convention=convention))
    robot = conversion.robot
    assert robot.ndof == moving
    states = random_states(robot, seed=3)
    states = {key: value[:20] for key, value in states.items()}
    names = [row.joint.joint.name for row in conversion.dh.rows]
    model, joints = pinocchio_chain(urdf, names, {})
    reference = pinocchio_chain_values(model, joints, states)
    assert_agree(casadi_values(build_model(robot).functions, states), reference, states, text)


VALID = (SOURCES / "broken" / "tree_without_tip.urdf").read_text()
HOSTILE = ["", "nan", "inf", "-1", "1e400", "abc", "0 0 0", "1 2", "1 2 3 4", "fixed", "floating", "planar", "base",
           "upper", "fore", "hand", "shoulder", "x" * 300, "\x00", "&amp;", "1e-320"]


@st.composite
def mutated(draw) -> str:
    text = VALID
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["attribute", "drop", "duplicate", "cut"]))
        rng = random.Random(draw(st.integers(0, 10 ** 9)))
        if kind == "attribute":
            quotes = [i for i, char in enumerate(text) if char == '"']
            if len(quotes) >= 2:
                k = rng.randrange(len(quotes) // 2) * 2
                start, end = quotes[k], quotes[k + 1]
                text = text[:start + 1] + draw(st.sampled_from(HOSTILE)).replace('"', "") + text[end:]
        elif kind in ("drop", "duplicate"):
            lines = text.splitlines(keepends=True)
            i = rng.randrange(len(lines))
            j = min(len(lines), i + rng.randrange(1, 8))
            block = lines[i:j]
            lines[i:j] = [] if kind == "drop" else block + block
            text = "".join(lines)
        else:
            text = text[:rng.randrange(len(text))]
    return text


@settings(max_examples=MUTATIONS, **PROPERTY)
@given(mutated(), st.sampled_from([None, "fore", "hand", "upper"]), st.booleans())
def test_mutated_urdfs_never_escape_as_a_traceback(tmp_path_factory, text, tip, lock):
    urdf = tmp_path_factory.mktemp("fuzz") / "mutated.urdf"
    urdf.write_text(text)
    locks = (("wrist", 0.1),) if lock else ()
    try:
        conversion = convert(urdf, ImportOptions(tip=tip, locks=locks))
    except RobotFileError as error:
        assert "\n" not in str(error) and str(error).startswith(f"{urdf}: ")
    else:
        assert conversion.robot.ndof >= 1
