"""The forward dynamics, the derivatives and the kinematics as firmware: the generated units
(NAME_forward_dynamics.c, NAME_derivatives.c, NAME_kinematics.c) build with the strict flags
under gcc and clang, run clean under the address and undefined-behaviour sanitizers, give the
same bits on AArch64 (cross-compiled, run under qemu) as on x86-64, and their single-precision
build agrees with the double one to FLOAT_RELATIVE. (Cortex-M7 and, in float, Cortex-M4F builds
of every source: tests/test_controller_c.py; no global or static data and no allocation in any
source: tests/test_emit.py.)"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from gen.emit import emit
from gen.model import build_model
from gen.robot import load

VECTORS = Path(__file__).parent / "firmware" / "extensions_vectors.c"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-ffp-contract=off"]
SANITIZERS = ["-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]
UNITS = ("forward_dynamics", "derivatives", "kinematics")
FLOAT_RELATIVE = 1e-5
FUNCTIONS = ("forward_dynamics", "mass_matrix_inverse", "inverse_dynamics_derivatives", "forward_dynamics_derivatives",
             "link_poses", "tool_pose", "tool_jacobian", "tool_jacobian_local", "tool_jacobian_dot_qd")


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    model = build_model(load("wam7"))
    out = tmp_path_factory.mktemp("generated")
    return {precision: emit(model, out, precision) for precision in ("double", "float")}


def build(compiler: str, flags: list[str], folder: Path, output: Path) -> Path:
    name = folder.name
    real = "float" if name.endswith("_float") else "double"
    sources = [folder / f"{name}_{unit}.c" for unit in UNITS]
    command = [compiler, *STRICT, *flags, f"-DPREFIX={name}", f"-DUPPER={name.upper()}",
               f'-DHEADER="{name}_dynamics.h"', f"-DREAL={real}", f"-I{folder}", "-o", str(output), str(VECTORS),
               *map(str, sources), "-lm"]
    result = subprocess.run(command, capture_output=True, text=True)
    assert result.returncode == 0, " ".join(command) + "\n" + result.stderr
    return output


def run(command: list) -> str:
    result = subprocess.run([str(part) for part in command], capture_output=True, text=True)
    assert result.returncode == 0 and "runtime error" not in result.stderr, result.stderr
    return result.stdout


def vectors(text: str) -> dict[str, np.ndarray]:
    """Tag -> (states, values) of the printed vectors."""
    rows: dict[str, list] = {}
    for line in text.splitlines():
        tag, *values = line.split()
        rows.setdefault(tag, []).append([float.fromhex(value) for value in values])
    return {tag: np.array(values) for tag, values in rows.items()}


@pytest.mark.parametrize("compiler, flags", [("gcc", ["-O2"]), ("clang", ["-O2"]), ("gcc", SANITIZERS)],
                         ids=["gcc", "clang", "gcc-sanitizers"])
def test_the_units_build_strictly_and_agree_across_compilers(folders, tmp_path, compiler, flags):
    """gcc -O2, clang -O2 and gcc with the sanitizers: the same bits (-ffp-contract=off)."""
    printed = run([build(compiler, flags, folders["double"], tmp_path / "vectors")])
    assert printed.count("\n") == 100 * 16  # 16 outputs per state
    reference = run([build("gcc", ["-O0"], folders["double"], tmp_path / "reference")])
    assert printed == reference


def test_aarch64_gives_the_same_bits(folders, tmp_path):
    native = run([build("gcc", ["-O2"], folders["double"], tmp_path / "native")])
    cross = build("aarch64-linux-gnu-gcc", ["-O2", "-static"], folders["double"], tmp_path / "aarch64")
    assert run(["qemu-aarch64", cross]) == native


def test_float_build_agrees_with_the_double_one(folders, tmp_path):
    """Per function, the worst relative error (Frobenius norm per state) of the float build
    against the double build, both at the same (float) states."""
    single = vectors(run([build("gcc", ["-O2", "-Wdouble-promotion"], folders["float"], tmp_path / "float")]))
    double = vectors(run([build("gcc", ["-O2"], folders["double"], tmp_path / "double")]))
    worst = {}
    for tag, values in double.items():
        error = np.linalg.norm(single[tag] - values, axis=1) / np.linalg.norm(values, axis=1)
        quantity = tag.split(".")[0]
        worst[quantity] = max(worst.get(quantity, 0.0), float(error.max()))
    assert sorted(worst) == sorted(FUNCTIONS) and all(error <= FLOAT_RELATIVE for error in worst.values()), worst
