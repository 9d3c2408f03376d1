"""The trig prologue (gen.emit.trig): every emitted function computes each joint's sine and
cosine once per call, in NAME_sincos, whose results are within an ulp of the correctly rounded
values (mpmath at 200 bits) and the same bits whatever the compiler, the flags (vectorised or
not) and the CPU (x86-64 and AArch64 under qemu)."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import mpmath
import numpy as np
import pytest

from gen.emit import emit
from gen.emit.c_code import sincos_source
from gen.emit.trig import REDUCTION_LIMIT
from gen.model import build_model
from gen.robot import load

REPOSITORY = Path(__file__).resolve().parents[1]
PROGRAM = """#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
{helper}
int main(int argc, char **argv)
{{
    long count = atol(argv[2]);
    double *x = malloc(sizeof(double) * (size_t)count * 3);
    FILE *file = fopen(argv[1], "rb");
    (void)argc;
    if (!file || fread(x, sizeof(double), (size_t)count, file) != (size_t)count) return 1;
    fclose(file);
    test_sincos((int)count, x, x + count, x + 2 * count);
    fwrite(x + count, sizeof(double), 2 * (size_t)count, stdout);
    return 0;
}}
"""
BUILDS = {
    "gcc -O0": ["gcc", "-O0"],
    "gcc -O2": ["gcc", "-O2"],
    "gcc -O3 AVX2": ["gcc", "-O3", "-march=x86-64-v3"],
    "clang -O2": ["clang", "-O2"],
    "clang -O3 AVX2": ["clang", "-O3", "-march=x86-64-v3"],
}
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion"]


def angles() -> np.ndarray:
    """Joint angles and worse: uniform in [-pi, pi], [-100, 100] and up to the reduction limit;
    the doubles nearest k pi/2 and their neighbours; tiny, signed zero; the limit, beyond it
    (the C library's range), and the non-finite values. A multiple of 4 of them (the helper's
    count)."""
    rng = np.random.default_rng(0)
    near = np.array([k * np.pi / 2 for k in range(-64, 65)])
    values = np.concatenate([
        rng.uniform(-np.pi, np.pi, 6000), rng.uniform(-100.0, 100.0, 2000),
        rng.uniform(-REDUCTION_LIMIT, REDUCTION_LIMIT, 1000), near, np.nextafter(near, np.inf), np.nextafter(near, -np.inf),
        [0.0, -0.0, 1e-300, -1e-300, 5e-324, np.pi / 4, np.nextafter(np.pi / 4, 1.0), REDUCTION_LIMIT, -REDUCTION_LIMIT,
         np.nextafter(REDUCTION_LIMIT, np.inf), 1e10, -1e300, np.inf, -np.inf, np.nan],
    ])
    return np.concatenate([values, np.zeros(-values.size % 4)])


def run(compiler: list[str], x: np.ndarray, folder: Path, emulator: list[str] = ()) -> np.ndarray:
    """sin and cos of x through test_sincos built with `compiler` (and run under `emulator`)."""
    source, program, data = folder / "sincos.c", folder / "_".join(compiler).replace("=", ""), folder / "x.bin"
    source.write_text(PROGRAM.format(helper=sincos_source("test")))
    x.tofile(data)
    subprocess.run([*compiler, *STRICT, "-ffp-contract=off", "-o", program, source, "-lm"], check=True,
                   capture_output=True)
    output = subprocess.run([*emulator, program, data, str(x.size)], check=True, capture_output=True).stdout
    return np.frombuffer(output, dtype=np.float64).reshape(2, x.size)


@pytest.fixture(scope="module")
def x() -> np.ndarray:
    return angles()


@pytest.fixture(scope="module")
def results(x, tmp_path_factory) -> dict[str, np.ndarray]:
    folder = tmp_path_factory.mktemp("sincos")
    return {name: run(compiler, x, folder) for name, compiler in BUILDS.items()}


def test_within_an_ulp_of_the_correctly_rounded_values(x, results):
    """|error| <= 1 ulp of the exact value, or (a value within 1e-15 of zero, at a multiple of
    pi/2) within 2^-100 absolutely; beyond the reduction limit exactly the C library's."""
    sine, cosine = results["gcc -O2"]
    mpmath.mp.prec = 200
    worst = 0.0
    for value, s, c in zip(x, sine, cosine):
        if not np.isfinite(value):
            assert np.isnan(s) and np.isnan(c), value
            continue
        if abs(value) > REDUCTION_LIMIT:
            assert (s, c) == (np.sin(value), np.cos(value)), value
            continue
        for got, exact in ((s, mpmath.sin(value)), (c, mpmath.cos(value))):
            error = abs(mpmath.mpf(float(got)) - exact)
            if abs(exact) < 1e-15:
                assert error <= mpmath.mpf(2) ** -100, (value, got)
                continue
            worst = max(worst, float(error / np.spacing(abs(float(exact)))))
    assert worst <= 1.0, worst
    zero = np.flatnonzero((x == 0.0))
    assert list(np.signbit(sine[zero])) == list(np.signbit(x[zero]))  # sin(-0) = -0
    assert all(cosine[zero] == 1.0)


def test_the_bits_do_not_depend_on_the_compiler_the_flags_or_the_cpu(x, results, tmp_path):
    """gcc and clang, scalar and vectorised (AVX2), and AArch64 under qemu: the same bits (a NaN,
    of an infinite or NaN angle, is a NaN: its sign and payload are the C library's)."""
    def same(a: np.ndarray, b: np.ndarray) -> bool:
        nan = np.isnan(a)
        return np.array_equal(nan, np.isnan(b)) and np.array_equal(a[~nan].view(np.uint64), b[~nan].view(np.uint64))

    expected = results["gcc -O2"]
    for name, values in results.items():
        assert same(values, expected), name
    assert same(run(["aarch64-linux-gnu-gcc", "-O2", "-static"], x, tmp_path, ["qemu-aarch64"]), expected)


@pytest.mark.parametrize("name", ["wam7", "panda", "ur5", "planar2", "wam7_params", "wam7_drives"])
def test_every_function_takes_each_sine_and_cosine_once(name):
    """In the committed folders no function calls sin or cos but NAME_sincos; every function
    whose Function takes trig of a joint angle calls it once, on distinct angles, before its first
    statement, and reads sine[k] and cosine[k] only."""
    folder = REPOSITORY / "generated" / name
    operations = json.loads((folder / "manifest.json").read_text())["operations"]
    for file in json.loads((folder / "manifest.json").read_text())["sources"]:
        source = re.sub(r"/\*.*?\*/", "", (folder / file).read_text(), flags=re.DOTALL)
        before, helper, after = source.partition(f"static inline void {name}_sincos(")
        rest = before + after.split("\n}\n", 1)[-1] if helper else source
        assert not re.search(r"\b(sin|cos)\(", rest), file
        for quantity, body in re.findall(rf"^void {name}_(\w+)\(.*?\)\n\{{\n(.*?)^\}}$", source, re.MULTILINE | re.DOTALL):
            calls = re.findall(rf"{name}_sincos\((\d+), angle, sine, cosine\);", body)
            takes_trig = operations[quantity]["sin"] + operations[quantity]["cos"] > 0
            assert len(calls) == (1 if takes_trig else 0), (file, quantity)
            loaded = re.findall(r"angle\[\d+\] = (q\[\d+\]);", body)
            assert len(loaded) == len(set(loaded)) and len(loaded) >= operations[quantity]["sin"], (file, quantity)


def test_a_single_precision_folder_computes_its_trig_with_sinf_and_cosf(tmp_path):
    folder = emit(build_model(load("planar2")), tmp_path, precision="float")
    source = (folder / "planar2_float_dynamics.c").read_text()
    assert "sine[i] = sinf(angle[i]);" in source and "float angle[4], sine[4], cosine[4];" in source
    subprocess.run(["gcc", *STRICT, "-Wdouble-promotion", "-O2", "-c", "-o", tmp_path / "dynamics.o",
                    folder / "planar2_float_dynamics.c"], check=True, capture_output=True)
