"""Robot files (gen.robot): the shipped ones load and document their numbers; each kind of bad
file (tests/robots/bad/) raises RobotFileError with a one-line `file: field: reason` message.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import sympy as sp

from gen.robot import ROBOTS_DIR, RobotFileError, load

BAD = Path(__file__).parent / "robots" / "bad"

# file in tests/robots/bad/, the field the message must name, a phrase of the reason
BAD_FILES = [
    ("missing_mass.toml", "link[1].mass", "missing"),
    ("wrong_type.toml", "link[1].a", "must be a number, got str"),
    ("boolean_mass.toml", "link[1].mass", "must be a number, got bool"),
    ("unknown_joint.toml", "link[1].joint", "unknown value 'spherical'"),
    ("unknown_convention.toml", "convention", "unknown value 'craig'"),
    ("negative_mass.toml", "link[1].mass", "must be positive"),
    ("zero_mass.toml", "link[1].mass", "must be positive"),
    ("not_positive_definite.toml", "link[1].inertia", "not positive definite"),
    ("triangle_inequality.toml", "link[1].inertia", "triangle inequality"),
    ("nan_length.toml", "link[1].a", "must be finite, got nan"),
    ("bad_name.toml", "name", "not a C identifier"),
    ("unknown_field.toml", "link[1].masss", "unknown field"),
    ("unknown_top_field.toml", "gravity_vector", "unknown field"),
    ("not_toml.toml", "file", "not valid TOML"),
    ("short_gravity.toml", "gravity", "list of 3 numbers"),
    ("no_links.toml", "link", "missing"),
    ("link_wrong_type.toml", "link", "array of [[link]] tables"),
    ("bad_angle.toml", "link[1].alpha", "not a number or 'k*pi/n'"),
    ("bad_limits.toml", "link[1].limits", "lower limit must be below upper"),
    ("negative_rotor_inertia.toml", "link[1].rotor_inertia", "must not be negative"),
]


@pytest.mark.parametrize("name, field, reason", BAD_FILES)
def test_bad_file_names_file_field_and_reason(name, field, reason):
    path = BAD / name
    with pytest.raises(RobotFileError) as caught:
        load(path)
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: {field}: ")
    assert reason in message
    assert (caught.value.path, caught.value.field) == (str(path), field)


def test_every_bad_fixture_is_covered():
    assert sorted(p.name for p in BAD.glob("*.toml")) == sorted(name for name, _, _ in BAD_FILES)


def test_missing_file(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(RobotFileError, match=re.escape(f"{path}: file: ")):
        load(path)


def test_bad_file_is_not_a_shipped_name():
    """A name that is not shipped is read as a path, and the error names that path."""
    with pytest.raises(RobotFileError, match=r"^no_such_robot: file: "):
        load("no_such_robot")


@pytest.mark.parametrize("name, ndof", [("wam7", 7), ("planar1", 1), ("planar2", 2)])
def test_shipped_robot_loads(name, ndof):
    robot = load(name)
    assert (robot.name, robot.ndof) == (name, ndof)
    assert robot.source == ROBOTS_DIR / f"{name}.toml"
    assert len(robot.standard_parameters()) == 10 * ndof


@pytest.mark.parametrize("name", ["wam7", "planar1", "planar2"])
def test_every_number_in_a_shipped_file_has_its_source_in_a_comment(name):
    """Each `key = value` line, except the structural name/convention/joint, carries a comment."""
    for number, line in enumerate((ROBOTS_DIR / f"{name}.toml").read_text().splitlines(), 1):
        key = line.split("=")[0].strip()
        if "=" in line and not line.lstrip().startswith("#") and key not in ("name", "convention", "joint"):
            assert "#" in line, f"{name}.toml:{number}: {line!r} has no source comment"


def test_wam7_is_the_ac02_set():
    """wam7.md: total moving mass 19.4555 kg (AC-02); products of inertia in tensor sign
    (AC-02's link-1 Pxy = -0.00213041, so the tensor's Ixy = +0.00213041); d7 = 0.06."""
    robot = load("wam7")
    assert abs(sum(link.mass for link in robot.links) - 19.4555) < 5e-5
    assert robot.links[0].inertia[3] == 0.00213041
    assert robot.links[6].d == 0.06
    assert [link.transmission for link in robot.links] == [42.0, 28.25, 28.25, 18.0, 9.48, 9.48, 14.93]
    assert robot.links[0].alpha == -sp.pi / 2 and robot.gravity == (0.0, 0.0, -9.81)


def test_angle_strings_are_exact(tmp_path):
    path = tmp_path / "angles.toml"
    text = (BAD.parent / "bad" / "zero_mass.toml").read_text().replace("mass = 0", "mass = 1.0")
    path.write_text(text.replace("alpha = 0", 'alpha = "-3*pi/4"').replace("theta = 0", "theta = 1.5707963267948966"))
    (link,) = load(path).links
    assert link.alpha == -3 * sp.pi / 4
    assert link.theta == sp.Float(1.5707963267948966, 17) and link.theta != sp.pi / 2


def test_vector_items_are_checked_one_by_one(tmp_path):
    """Zeros are numbers like any other; a bad item is named with its index."""
    text = (BAD / "zero_mass.toml").read_text().replace("mass = 0", "mass = 1.0")
    text = text.replace("com = [0.0, 0.0, 0.0]", "com = [0, 0.0, 0]")
    path = tmp_path / "vector.toml"
    path.write_text(text)
    (link,) = load(path).links
    assert link.com == (0.0, 0.0, 0.0) and all(isinstance(value, float) for value in link.com)
    com = re.search(r"com = \[([^\]]*)\]", text)
    items = [item.strip() for item in com.group(1).split(",")]
    for k, bad in ((1, '"0"'), (2, "true"), (0, "inf")):
        path.write_text(text.replace(com.group(0), "com = [" + ", ".join(items[:k] + [bad] + items[k + 1:]) + "]"))
        with pytest.raises(RobotFileError) as caught:
            load(path)
        assert caught.value.field == f"link[1].com[{k}]", str(caught.value)
