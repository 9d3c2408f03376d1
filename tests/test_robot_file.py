"""Robot files (gen.robot): the shipped ones load and document their numbers; each kind of bad
file (tests/robots/bad/) raises RobotFileError with a one-line `file: field: reason` message;
each kind of valid but physically odd file (tests/robots/odd/) loads with one warning naming
file, field and reason, and strict loading refuses it.
"""

from __future__ import annotations

import os
import re
import tomllib
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio_reference as ref
import pytest
import sympy as sp
import tomli_w

from gen.emit import emit
from gen.model import build_model
from gen.robot import MAX_MAGNITUDE, NAME_MAX_LENGTH, ROBOTS_DIR, SHOWN_CHARACTERS, RobotFileError, load

BAD = Path(__file__).parent / "robots" / "bad"
ODD = Path(__file__).parent / "robots" / "odd"

# file in tests/robots/bad/, the field the message must name, a phrase of the reason
BAD_FILES = [
    ("missing_mass.toml", "link[1].mass", "missing"),
    ("wrong_type.toml", "link[1].a", "must be a number, got str"),
    ("boolean_mass.toml", "link[1].mass", "must be a number, got bool"),
    ("unknown_joint.toml", "link[1].joint", "unknown value 'spherical'"),
    ("unknown_convention.toml", "convention", "unknown value 'craig'"),
    ("negative_mass.toml", "link[1].mass", "must not be negative, got -1.0"),
    ("indefinite_inertia.toml", "link[1].inertia", "not positive semi-definite (principal moments [-0.1, 0.1, 0.3])"),
    ("nan_length.toml", "link[1].a", "must be finite, got nan"),
    ("huge_length.toml", "link[1].a", "must be at most 1e+50 in magnitude, got 1e+160"),
    ("angle_divides_by_zero.toml", "link[1].alpha", "'-pi/000' divides by zero"),
    ("angle_with_long_integer.toml", "link[1].alpha", "k and n of 'k*pi/n' have at most 9 digits"),
    ("integer_too_long.toml", "file", "not valid TOML (Exceeds the limit (4300 digits)"),
    ("nested_too_deep.toml", "file", "not valid TOML (arrays or tables nested too deeply)"),
    ("long_name.toml", "name", "must have at most 39 characters, got 240"),
    ("not_utf8.toml", "file", "not UTF-8 text"),
    ("bad_name.toml", "name", "not a C identifier"),
    ("double_underscore_name.toml", "name", "'two__link' is not a C identifier of the form [a-z][a-z0-9_]* without '__'"),
    ("trailing_underscore_name.toml", "name", "'twolink_' is not a C identifier"),
    ("unknown_field.toml", "link[1].masss", "unknown field"),
    ("unknown_top_field.toml", "gravity_vector", "unknown field"),
    ("not_toml.toml", "file", "not valid TOML"),
    ("short_gravity.toml", "gravity", "list of 3 numbers"),
    ("no_links.toml", "link", "missing"),
    ("link_wrong_type.toml", "link", "array of [[link]] tables"),
    ("bad_angle.toml", "link[1].alpha", "not a number or 'k*pi/n'"),
    ("bad_limits.toml", "link[1].limits", "lower limit must be below upper"),
    ("negative_rotor_inertia.toml", "link[1].rotor_inertia", "must not be negative"),
    ("negative_viscous.toml", "link[1].viscous", "must not be negative, got -0.2"),
    ("negative_coulomb.toml", "link[1].coulomb", "must not be negative, got -1.5"),
    ("zero_coulomb_width.toml", "coulomb_width", "must be positive, got 0.0"),
    ("coulomb_without_width.toml", "coulomb_width", "missing: link[1].coulomb needs the width"),
    ("zero_transmission.toml", "link[1].transmission", "must be positive, got 0.0"),
    ("tool_unknown_field.toml", "tool.rotation", "unknown field (expected one of ['rpy', 'xyz'])"),
    ("tool_short_xyz.toml", "tool.xyz", "must be a list of 3 numbers"),
    ("tool_bad_angle.toml", "tool.rpy[1]", "'90 deg' is not a number or 'k*pi/n'"),
    ("tool_not_a_table.toml", "tool", "must be a table ([tool]), got float"),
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


# file in tests/robots/odd/, the field its one warning names, a phrase of the reason
ODD_FILES = [
    ("zero_mass.toml", "link[1].mass", "zero mass with a non-zero inertia tensor"),
    ("triangle_inequality.toml", "link[1].inertia", "violates the triangle inequality (principal moments [0.1, 0.1, 0.3]"),
    ("massless_com.toml", "link[1].com", "zero mass with a centre of mass away from the origin"),
    ("length_in_mm.toml", "link[1].a", "425 m is longer than 100 m"),
    ("mass_in_grams.toml", "link[1].mass", "12000 kg is above 10 t"),
    ("gravity_in_cm.toml", "gravity", "magnitude 981 m/s^2 is not about 9.81"),
    ("inertia_in_kg_mm2.toml", "link[1].inertia", "radius of gyration sqrt(I/m) = 100 m is over 10 times the robot's size 0.1 m"),
    ("tool_in_mm.toml", "tool.xyz", "150 m from the last link frame is longer than 100 m"),
]


@pytest.mark.parametrize("name, field, reason", ODD_FILES)
def test_odd_file_loads_with_one_warning_and_strict_refuses_it(name, field, reason):
    path = ODD / name
    (warning,) = load(path).warnings
    assert (warning.path, warning.field) == (str(path), field)
    assert str(warning).startswith(f"{path}: {field}: ") and reason in str(warning) and "\n" not in str(warning)
    with pytest.raises(RobotFileError) as caught:
        load(path, strict=True)
    assert str(caught.value) == str(warning)


def test_every_odd_fixture_is_covered():
    assert sorted(p.name for p in ODD.glob("*.toml")) == sorted(name for name, _, _ in ODD_FILES)


def test_shipped_robots_have_no_warnings():
    for path in sorted(ROBOTS_DIR.glob("*.toml")):
        assert load(path, strict=True).warnings == ()


def test_semi_definite_tensors_within_the_tolerance_are_accepted_silently(tmp_path):
    """A rod (one zero principal moment), a point mass (all zero), a thin plate on the
    triangle-inequality boundary, and a rod whose zero moment came out at -1e-9 relative
    (rounded, rotated data): valid, and no warning."""
    template = (ODD / "zero_mass.toml").read_text().replace("mass = 0", "mass = 2.0")
    for inertia in ("[0.0, 0.02, 0.02, 0.0, 0.0, 0.0]", "[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
                    "[0.01, 0.02, 0.03, 0.0, 0.0, 0.0]", "[0.01, 0.01, 0.02, 0.01, 0.0, 0.0]",
                    "[0.01000000002, 0.01, 0.02, 0.01, 0.0, 0.0]".replace("0.01000000002", "0.00999999998")):
        path = tmp_path / "rod.toml"
        path.write_text(template.replace("[0.1, 0.1, 0.1, 0.0, 0.0, 0.0]", inertia))
        assert load(path, strict=True).warnings == (), inertia


def test_a_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + (ROBOTS_DIR / "planar1.toml").read_bytes())
    assert load(path) == load("planar1")


def test_only_regular_files_are_read(tmp_path):
    """A FIFO is refused without blocking on it; a directory is refused too."""
    fifo = tmp_path / "robot.toml"
    os.mkfifo(fifo)
    with pytest.raises(RobotFileError, match=re.escape(f"{fifo}: file: not a regular file (a FIFO)")):
        load(fifo)
    with pytest.raises(RobotFileError, match=re.escape(f"{tmp_path}: file: not a regular file (a directory)")):
        load(tmp_path)


def test_a_path_that_is_not_utf8_is_a_one_line_error(tmp_path):
    path = Path(os.fsdecode(os.fsencode(tmp_path) + b"/caf\xe9.toml"))
    path.write_bytes((ROBOTS_DIR / "planar1.toml").read_bytes())
    with pytest.raises(RobotFileError) as caught:
        load(path)
    assert caught.value.field == "file" and "not valid UTF-8" in str(caught.value)
    assert str(caught.value).isprintable() and "\\udce9" in str(caught.value)


def test_name_length_limit(tmp_path):
    template = (ROBOTS_DIR / "planar1.toml").read_text()
    path = tmp_path / "named.toml"
    path.write_text(template.replace('name = "planar1"', f'name = "{"n" * NAME_MAX_LENGTH}"'))
    assert load(path).name == "n" * NAME_MAX_LENGTH
    path.write_text(template.replace('name = "planar1"', f'name = "{"n" * 100_000}"'))
    with pytest.raises(RobotFileError, match="name: must have at most 39 characters, got 100000") as caught:
        load(path)
    assert len(str(caught.value)) < len(str(path)) + 150


def test_echoed_values_are_cut_and_kept_on_one_line(tmp_path):
    """An unknown key or a bad string of any length, with newlines in it, gives a short line."""
    template = (ROBOTS_DIR / "planar1.toml").read_text()
    path = tmp_path / "echo.toml"
    for old, new, field in (('joint = "revolute"', 'joint = "' + "x\\n" * 10_000 + '"', "link[1].joint"),
                            ("a = 1.0", '"' + "key\\n" * 10_000 + '" = 1.0\na = 1.0', "link[1].'"),
                            ("alpha = 0", 'alpha = "' + "pi\\n" * 10_000 + '"', "link[1].alpha")):
        assert old in template
        path.write_text(template.replace(old, new, 1))
        with pytest.raises(RobotFileError) as caught:
            load(path)
        message = str(caught.value)
        assert message.startswith(f"{path}: {field}") and "\n" not in message, message
        assert len(message) < len(str(path)) + 4 * SHOWN_CHARACTERS + 200, message


def test_magnitudes_are_bounded(tmp_path):
    """MAX_MAGNITUDE itself is accepted; beyond it (a float, or an integer of any size) is not."""
    template = (ROBOTS_DIR / "planar1.toml").read_text()
    path = tmp_path / "big.toml"
    for value, accepted in (("1e50", True), ("-1e50", True), ("1.0000000000000001e50", True),
                            ("1.0000000000000002e50", False), ("1" + "0" * 400, False)):
        path.write_text(template.replace("a = 1.0", f"a = {value}"))
        if accepted:
            assert abs(load(path).links[0].a) == MAX_MAGNITUDE
        else:
            with pytest.raises(RobotFileError, match=r"link\[1\]\.a: must be at most 1e\+50 in magnitude"):
                load(path)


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
    text = (ODD / "zero_mass.toml").read_text().replace("mass = 0", "mass = 1.0")
    path.write_text(text.replace("alpha = 0", 'alpha = "-3*pi/4"').replace("theta = 0", "theta = 1.5707963267948966"))
    (link,) = load(path).links
    assert link.alpha == -3 * sp.pi / 4
    assert link.theta == sp.Float(1.5707963267948966, 17) and link.theta != sp.pi / 2


def test_vector_items_are_checked_one_by_one(tmp_path):
    """Zeros are numbers like any other; a bad item is named with its index."""
    text = (ODD / "zero_mass.toml").read_text().replace("mass = 0", "mass = 1.0")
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


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_the_magnitude_bound_keeps_every_constant_of_the_model_finite(convention, tmp_path):
    """Every number at +-MAX_MAGNITUDE (random signs; angles too): the model's constants are
    products of at most three of them, about 1e151 here, and the C emitter writes them all."""
    rng = np.random.default_rng(1)
    data = tomllib.loads((Path(__file__).parent / "robots" / "prismatic_modified.toml").read_text())
    data["convention"] = convention
    data["gravity"] = [float(v) for v in rng.choice([-MAX_MAGNITUDE, MAX_MAGNITUDE], 3)]
    for link in data["link"]:
        link.pop("limits", None)
        for key in ("a", "d", "alpha", "theta"):
            link[key] = float(rng.choice([-MAX_MAGNITUDE, MAX_MAGNITUDE]))
        link["mass"] = MAX_MAGNITUDE
        link["com"] = [float(v) for v in rng.choice([-MAX_MAGNITUDE, MAX_MAGNITUDE], 3)]
        link["inertia"] = [MAX_MAGNITUDE] * 3 + [0.0] * 3
    path = tmp_path / "huge.toml"
    path.write_text(tomli_w.dumps(data))
    robot = load(path)
    for runtime_parameters in (False, True):
        model = build_model(robot, runtime_parameters)
        constants = [function.instruction_constant(k) for function in model.functions.values()
                     for k in range(function.n_instructions()) if function.instruction_id(k) == ca.OP_CONST]
        assert np.isfinite(constants).all() and max(np.abs(constants)) < 1e155
        emit(model, tmp_path / "out")


def test_the_tool_is_a_fixed_transform_with_exact_angles(tmp_path):
    """[tool] xyz and rpy (URDF's convention, R = Rz(yaw) Ry(pitch) Rx(roll)); "k*pi/n" angles
    give exact zeros and ones; without [tool] the tool is the last link frame (identity)."""
    path = tmp_path / "tool.toml"
    text = (ODD / "zero_mass.toml").read_text().replace("mass = 0", "mass = 1.0")
    path.write_text(text + '\n[tool]\nxyz = [0.1, -0.2, 0.3]\nrpy = ["pi/2", 0.4, "-pi/4"]\n')
    tool = load(path).tool
    assert tool.xyz == (0.1, -0.2, 0.3) and tool.rpy[0] == sp.pi / 2 and tool.rpy[2] == -sp.pi / 4
    expected = ref.rot_z(-np.pi / 4) @ ref.rot_y(0.4) @ ref.rot_x(np.pi / 2)
    np.testing.assert_allclose(tool.rotation(), expected, rtol=0, atol=1e-15)
    path.write_text(text + '\n[tool]\nrpy = ["pi/2", 0, 0]\n')
    assert load(path).tool.rotation() == ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0))
    path.write_text(text)
    assert load(path).tool.rotation() == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    assert load(path).tool.xyz == (0.0, 0.0, 0.0)
