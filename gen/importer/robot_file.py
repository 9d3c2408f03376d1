"""DH table -> the text of a robot file (gen.robot's TOML), and the table as a person reads it.

Numbers are written so that the file is the conversion's result to the last bit that matters:
differences below round-off (ROUNDOFF relative to the robot's size, its heaviest tensor entry or
|g|) are written as exact zeros, angles within ROUNDOFF of a multiple of pi/12 as the exact
'k*pi/n', and every other number as the shortest decimal within 2 units in the last place of the
computed double or within 1e-16 of the scale it was computed at (0.10915 rather than
0.10915000000000001). The file's comments name the source
(file name and SHA-256), the command, the chain, what was merged, locked and removed, and the
table with each row's joint and zero offset, and the tool (--tool) the [tool] table places: the
named frame in the last DH frame, its origin tidied as a length and its rotation as roll, pitch
and yaw (T = Tr(xyz) Rz(yaw) Ry(pitch) Rx(roll)), tidied as angles.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from gen.importer.chain import Chain
from gen.importer.dh import DhTable
from gen.importer.right_angles import ROUNDOFF

ANGLE_STEP = 12  # exact angles are multiples of pi/12
TIDY = ROUNDOFF / 100  # a computed number may be written this much (relative to its scale) off
HEADINGS = {
    "modified": ("alpha_{i-1}", "a_{i-1}", "theta_i", "d_i"),
    "standard": ("theta_i", "d_i", "a_i", "alpha_i"),
}
FORMULAS = {
    "modified": "modified DH (Craig): T(i-1,i) = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)",
    "standard": "standard DH (Spong): T(i-1,i) = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)",
}


def tidy(value: float, scale: float = 0.0) -> float:
    """The shortest decimal within 2 ulp of `value`, or within TIDY * `scale` (the round-off of
    a quantity computed from numbers of that size)."""
    value = float(value)
    if value == 0.0:
        return 0.0
    tolerance = max(2 * math.ulp(value), TIDY * scale)
    for digits in range(1, 18):
        candidate = float(f"{value:.{digits}g}")
        if abs(candidate - value) <= tolerance:
            return candidate
    return value


def length(value: float, size: float) -> float:
    """A length (or COM coordinate) of a robot of `size`: 0 below round-off, else tidied."""
    return 0.0 if abs(value) <= ROUNDOFF * size else tidy(value, size)


def angle(value: float) -> str | float:
    """'k*pi/n' if `value` is within ROUNDOFF of a multiple of pi/ANGLE_STEP, else the number."""
    steps = round(value / (math.pi / ANGLE_STEP))
    if abs(value - steps * math.pi / ANGLE_STEP) > ROUNDOFF:
        return tidy(value)
    if steps == 0:
        return 0.0
    ratio = Fraction(steps, ANGLE_STEP)
    k = "" if abs(ratio.numerator) == 1 else f"{abs(ratio.numerator)}*"
    sign = "-" if ratio < 0 else ""
    return f"{sign}{k}pi" + ("" if ratio.denominator == 1 else f"/{ratio.denominator}")


def _toml(value) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(item) for item in value) + "]"
    return repr(float(value))


def size_of(table: DhTable) -> float:
    """A length the robot does not exceed: the frames' distances from the base, at least 1 mm."""
    return max([1e-3] + [float(np.linalg.norm(row.frame[:3, 3])) for row in table.rows])


def rows(table: DhTable) -> list[dict[str, object]]:
    """Each row's robot-file fields (module docstring's writing rules)."""
    size = size_of(table)
    result = []
    for i, row in enumerate(table.rows):
        joint = row.joint.joint
        mass, com, tensor = table.inertia(i)
        heaviest = float(np.abs(tensor).max())
        entries = [tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2]]
        fields: dict[str, object] = {
            "joint": "prismatic" if joint.kind == "prismatic" else "revolute",
            "a": length(row.a, size), "alpha": angle(row.alpha), "d": length(row.d, size), "theta": angle(row.theta),
            "mass": tidy(mass), "com": [length(c, size) if mass > 0 else 0.0 for c in com],
            "inertia": [0.0 if abs(v) <= ROUNDOFF * heaviest else tidy(v, heaviest) for v in entries],
        }
        if joint.kind != "continuous" and joint.limits and joint.limits[0] < joint.limits[1]:
            fields["limits"] = [tidy(v) for v in joint.limits]
        for key, value in (("effort", joint.effort), ("velocity", joint.velocity)):
            if value:
                fields[key] = tidy(value)
        for key, value in (("rotor_inertia", joint.armature), ("viscous", joint.damping), ("coulomb", joint.friction)):
            if value:
                fields[key] = tidy(value)
        result.append(fields)
    return result


def tool_fields(table: DhTable, chain: Chain) -> dict[str, list] | None:
    """The [tool] table of the chain's tool (module docstring), or None without one."""
    if chain.tool is None:
        return None
    transform = np.linalg.inv(table.rows[-1].frame) @ chain.tool.frame
    size = size_of(table)
    return {"xyz": [length(v, size) for v in transform[:3, 3]], "rpy": [angle(v) for v in roll_pitch_yaw(transform)]}


def roll_pitch_yaw(transform: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of the rotation R = Rz(yaw) Ry(pitch) Rx(roll) of `transform`; at
    pitch = +-pi/2 (roll and yaw turn about the same axis) roll = 0."""
    r = transform[:3, :3]
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.hypot(r[0, 0], r[1, 0]) <= ROUNDOFF:
        return 0.0, pitch, math.atan2(-r[0, 1], r[1, 1])
    return math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])


def gravity(table: DhTable) -> list[float]:
    magnitude = float(np.linalg.norm(table.gravity))
    return [0.0 if abs(g) <= ROUNDOFF * magnitude else tidy(g, magnitude) for g in table.gravity]


def _shown(value: object) -> str:
    if isinstance(value, str):
        return value
    return f"{value:.12g}"


def _with_q(value: object, q: str) -> str:
    """`q` plus a constant offset, as the table shows it."""
    if value in (0.0, "0"):
        return q
    text = _shown(value)
    return f"{q} - {text[1:]}" if text.startswith("-") else f"{q} + {text}"


def table_lines(table: DhTable, fields: list[dict[str, object]]) -> list[str]:
    """The DH table: one line per row with the source joint, q where it enters, the offsets."""
    alpha_h, a_h, theta_h, d_h = ("alpha_{i-1}", "a_{i-1}", "theta_i", "d_i")
    header = ["row", "joint", "type"]
    names = list(HEADINGS[table.convention])
    lines = []
    for i, (row, values) in enumerate(zip(table.rows, fields), start=1):
        revolute = values["joint"] == "revolute"
        theta = _with_q(values["theta"], f"q{i}") if revolute else _shown(values["theta"])
        d = _shown(values["d"]) if revolute else _with_q(values["d"], f"q{i}")
        cells = {alpha_h: _shown(values["alpha"]), a_h: _shown(values["a"]), theta_h: theta, d_h: d,
                 "alpha_i": _shown(values["alpha"]), "a_i": _shown(values["a"])}
        lines.append([str(i), row.joint.joint.name, row.joint.joint.kind] + [cells[name] for name in names])
    widths = [max(len(cell) for cell in column) for column in zip(header + names, *lines)]
    return [FORMULAS[table.convention]] + ["  ".join(cell.ljust(width) for cell, width in zip(line, widths)).rstrip()
                                           for line in [header + names] + lines]


def robot_file_text(name: str, table: DhTable, chain: Chain, command: str, coulomb_width: float) -> str:
    """The robot file (module docstring)."""
    fields = rows(table)
    tree = chain.tree
    merged = [f"link {i}: {' + '.join(row.joint.body.links) or '(no inertial)'}" for i, row in
              enumerate(table.rows, start=1)]
    locked = ", ".join(f"{joint} = {value:g}" for joint, value in chain.locked.items()) or "none"
    tool = tool_fields(table, chain)
    tool_line = [] if chain.tool is None else [
        f"# Tool: {chain.tool.name}, fixed to {chain.tip} through {', '.join(chain.tool.joints) or 'no joint'};",
        f"# [tool] is its frame in DH frame {len(table.rows)}, T = Tr(xyz) Rz(yaw) Ry(pitch) Rx(roll)."]
    lines = [
        f"# {name}: converted by `{command}`.",
        f"# Source: {tree.source.name} ({tree.format}, sha256 {tree.sha256}).",
        f"# Chain: {chain.base} -> {chain.tip}, {len(table.rows)} joints; locked: {locked}"
        + (f"; removed: {', '.join(chain.removed)}" if chain.removed else "") + ".",
        *tool_line,
        "# Mass, COM and tensor of link i: the source links it moves rigidly, merged (fixed and locked",
        "# joints), moved exactly into DH frame i (source frame i and DH frame i differ by a constant",
        "# rigid transform). Links merged per row:",
        *[f"#   {line}" for line in merged],
        "# Joint i's zero is the source's (q = 0 in both); the constants in theta_i / d_i are the offsets.",
        *[f"#   {line}" for line in table_lines(table, fields)],
        f'name = "{name}"',
        f'convention = "{table.convention}"',
        f"gravity = {_toml(gravity(table))}  # m/s^2 in DH frame 0 (the source's gravity, base placement folded in)",
    ]
    if any("coulomb" in values for values in fields):
        lines.append(f"coulomb_width = {_toml(coulomb_width)}  # rad/s (m/s): not in the source, assumed")
    for i, (row, values) in enumerate(zip(table.rows, fields), start=1):
        joint = row.joint.joint
        lines += ["", f"[[link]]  # row {i}: {joint.kind} joint {joint.name} moves {joint.child}"]
        lines += [f"{key} = {_toml(value)}" for key, value in values.items()]
    if tool is not None:
        lines += ["", f"[tool]  # {chain.tool.name}"] + [f"{key} = {_toml(value)}" for key, value in tool.items()]
    return "\n".join(lines) + "\n"
