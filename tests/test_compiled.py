"""The compiled Python API (wamrc.dynamics.compiled, wamrc/dynamics/extension.c): batched calls
equal single calls bit for bit (also split over threads), out= writes in place, the functions
are exactly those the manifest lists, and every kind of bad argument gets a clear error.

Correctness of the numbers themselves is proven elsewhere (test_against_pinocchio,
test_plant, test_emit); here the reference is the single call, whose C path is the one those
tests check against CasADi.
"""

from __future__ import annotations

import ctypes
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from gen.robot import load
from wamrc.dynamics.compiled import CompiledDynamics

GENERATED_DIR = Path(__file__).resolve().parents[1] / "generated"  # the committed folders
FOLDERS = ("wam7", "wam7_params", "planar1", "ur5")
STATES = 50


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("compiled")


@pytest.fixture(scope="module", params=FOLDERS)
def dynamics(request, build_dir) -> CompiledDynamics:
    return CompiledDynamics.load(GENERATED_DIR / request.param, build_dir=build_dir)


@pytest.fixture(scope="module")
def wam(build_dir) -> CompiledDynamics:
    return CompiledDynamics.load(GENERATED_DIR / "wam7", build_dir=build_dir)


def batch_inputs(dynamics: CompiledDynamics, quantity: str, count: int, seed: int) -> list[np.ndarray]:
    """Random inputs of `count` states (p: the robot's parameters scaled per state)."""
    rng = np.random.default_rng(seed)
    kernel = dynamics.kernels[quantity]
    inputs = []
    for name in kernel.inputs:
        if name == "p":
            nominal = np.array(load("wam7").standard_parameters())
            inputs.append(nominal * rng.uniform(0.8, 1.2, (count, nominal.size)))
        else:
            inputs.append(rng.uniform(-2.0, 2.0, (count, *kernel.shapes[name])))
    return inputs


def single_calls(kernel, inputs: list[np.ndarray]):
    """The per-state results stacked: an array, or a tuple of arrays for a kernel of several outputs."""
    results = [kernel(*state) for state in zip(*inputs)]
    return tuple(np.array(part) for part in zip(*results)) if isinstance(results[0], tuple) else np.array(results)


def test_the_functions_are_those_of_the_manifest(dynamics):
    manifest = json.loads((GENERATED_DIR / dynamics.name / "manifest.json").read_text())
    assert set(dynamics.kernels) == set(manifest["functions"])
    for quantity, function in manifest["functions"].items():
        kernel = getattr(dynamics, quantity)
        assert kernel is dynamics.kernels[quantity] and kernel.symbol == function["symbol"]
        assert kernel.shapes == {p["name"]: tuple(p["shape"]) for p in function["parameters"]}
        assert kernel.inputs == tuple(p["name"] for p in function["parameters"] if p["direction"] == "in")
        assert dynamics.parameters(quantity) == tuple(p["name"] for p in function["parameters"])
    assert dynamics.mass_matrix.shapes["M"] == (dynamics.ndof, dynamics.ndof)  # also at one DOF


def test_batched_calls_equal_single_calls_bit_for_bit(dynamics):
    for quantity, kernel in dynamics.kernels.items():
        inputs = batch_inputs(dynamics, quantity, STATES, seed=1)
        expected = single_calls(kernel, inputs)
        batched = kernel(*inputs)
        first = batched[0] if isinstance(batched, tuple) else batched
        assert first.shape == (STATES, *kernel.shapes[kernel.outputs[0]])
        for threads in (1, 2, 3, 64):
            result = kernel(*inputs, threads=threads)
            for got, want in zip(*((result, expected) if isinstance(expected, tuple) else ((result,), (expected,)))):
                np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("folder", ["wam7", "wam7_params", "wam7_drives", "panda", "planar1"])
def test_bias_is_coriolis_plus_gravity_single_and_batched(folder, build_dir):
    """NAME_bias(q, qd) = V + G = tau(q, qd, 0) to 1e-12 of its scale, one state at a time and
    batched (p: one per state), in every variant of the shipped folders."""
    dynamics = CompiledDynamics.load(GENERATED_DIR / folder, build_dir=build_dir)
    inputs = batch_inputs(dynamics, "bias", STATES, seed=11)
    q, qd, p = inputs[0], inputs[1], inputs[2:]
    expected = dynamics.coriolis(q, qd, *p) + dynamics.gravity(q, *p)
    scale = np.abs(expected).max()
    for bias in (dynamics.bias(q, qd, *p), single_calls(dynamics.bias, inputs)):
        np.testing.assert_allclose(bias, expected, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(bias, dynamics.inverse_dynamics(q, qd, np.zeros_like(q), *p), rtol=0, atol=1e-12 * scale)


def test_an_unbatched_input_is_used_for_every_state(build_dir):
    dynamics = CompiledDynamics.load(GENERATED_DIR / "wam7_params", build_dir=build_dir)
    q, qd, qdd, p = batch_inputs(dynamics, "inverse_dynamics", STATES, seed=2)
    expected = np.array([dynamics.inverse_dynamics(*state, p[0]) for state in zip(q, qd, qdd)])
    np.testing.assert_array_equal(dynamics.inverse_dynamics(q, qd, qdd, p[0]), expected)
    np.testing.assert_array_equal(dynamics.inverse_dynamics(q, qd, qdd, p=p[0]), expected)
    np.testing.assert_array_equal(dynamics.inverse_dynamics(q, qd[0], qdd, p),
                                  dynamics.inverse_dynamics(q, np.tile(qd[0], (STATES, 1)), qdd, p))


def test_out_is_written_and_returned(wam):
    q, qd, qdd = batch_inputs(wam, "inverse_dynamics", STATES, seed=3)
    tau, mass = np.full(7, np.nan), np.full((7, 7), np.nan)
    assert wam.inverse_dynamics(q[0], qd[0], qdd[0], out=tau) is tau
    assert wam.mass_matrix(q[0], out=mass) is mass
    np.testing.assert_array_equal(tau, wam.inverse_dynamics(q[0], qd[0], qdd[0]))
    np.testing.assert_array_equal(mass, wam.mass_matrix(q[0]))
    masses = np.empty((STATES, 7, 7))
    assert wam.mass_matrix(q, out=masses, threads=2) is masses
    np.testing.assert_array_equal(masses, wam.mass_matrix(q))
    assert wam.mass_matrix(np.empty((0, 7))).shape == (0, 7, 7)


def test_inputs_are_converted_when_they_are_not_contiguous_float64(wam):
    q, qd, qdd = batch_inputs(wam, "inverse_dynamics", 4, seed=4)
    expected = wam.inverse_dynamics(q, qd, qdd)
    log = np.hstack([q, qd, qdd])  # rows of a log: columns are strided views
    np.testing.assert_array_equal(wam.inverse_dynamics(log[:, :7], log[:, 7:14], log[:, 14:]), expected)
    np.testing.assert_array_equal(wam.inverse_dynamics(q[0].tolist(), qd[0], qdd[0]), expected[0])
    np.testing.assert_array_equal(wam.gravity(np.arange(7)), wam.gravity(np.arange(7.0)))
    np.testing.assert_array_equal(wam.gravity(q[0].astype(np.float32)), wam.gravity(q[0].astype(np.float32).astype(float)))
    np.testing.assert_array_equal(wam.gravity(q[0].astype(">f8")), wam.gravity(q[0]))


def test_bad_inputs_get_clear_errors(wam):
    q = np.zeros(7)
    cases = [
        (ValueError, r"wam7_inverse_dynamics: qd must have shape \(7,\) or \(N, 7\), got \(6,\)",
         lambda: wam.inverse_dynamics(q, np.zeros(6), q)),
        (ValueError, r"wam7_gravity: q must have shape \(7,\) or \(N, 7\), got \(2, 3, 7\)",
         lambda: wam.gravity(np.zeros((2, 3, 7)))),
        (ValueError, r"wam7_inverse_dynamics: qd holds 4 states but an earlier input holds 3",
         lambda: wam.inverse_dynamics(np.zeros((3, 7)), np.zeros((4, 7)), q)),
        (TypeError, r"wam7_gravity: q must be float64 or safely castable to it \(.*complex",
         lambda: wam.gravity(q + 1j)),
        (TypeError, r"wam7_gravity: q must be float64 or safely castable to it",
         lambda: wam.gravity(["a"] * 7)),
        (ValueError, r"wam7_gravity: q\[3\] is nan; inputs must be finite",
         lambda: wam.gravity(np.where(np.arange(7) == 3, np.nan, 0.0))),
        (ValueError, r"wam7_coriolis: qd\[2, 5\] is -inf; inputs must be finite",
         lambda: wam.coriolis(np.zeros((3, 7)), np.where(np.arange(21).reshape(3, 7) == 19, -np.inf, 0.0))),
        (TypeError, r"wam7_gravity takes 1 input \(q\), got 2", lambda: wam.gravity(q, q)),
        (TypeError, r"wam7_coriolis: missing input qd", lambda: wam.coriolis(q)),
        (TypeError, r"wam7_coriolis got input 'q' twice", lambda: wam.coriolis(q, q, q=q)),
        (TypeError, r"wam7_gravity got an unexpected keyword argument 'p'", lambda: wam.gravity(q, p=q)),
        (ValueError, r"wam7_gravity: threads must be 1 \.\. 256, got 0", lambda: wam.gravity(q, threads=0)),
    ]
    for error, message, call in cases:
        with pytest.raises(error, match=message):
            call()


def test_extreme_finite_values_are_accepted(wam):
    """The finiteness check looks at exponent bits: the largest, subnormal and signed-zero
    values pass and are computed with (the results of the largest may overflow; that is the
    arithmetic's business); subnormal and zero velocities and accelerations give the gravity
    torque at rest (their products underflow to zero; the two functions' operation orders
    differ, so to rounding)."""
    tiny, huge = np.nextafter(0.0, 1.0), np.finfo(float).max
    at_rest = wam.gravity(np.zeros(7))
    for value in (huge, -huge, tiny, -tiny, -0.0):
        single = wam.inverse_dynamics(np.zeros(7), np.full(7, value), np.full(7, value))
        batch = wam.inverse_dynamics(np.zeros((2, 7)), np.full((2, 7), value), np.zeros(7))
        assert single.shape == (7,) and batch.shape == (2, 7)
        if abs(value) < 1.0:
            scale = 1e-14 * np.abs(at_rest).max()
            np.testing.assert_allclose(single, at_rest, rtol=0, atol=scale)
            np.testing.assert_allclose(batch, np.stack([at_rest, at_rest]), rtol=0, atol=scale)
        else:
            assert not np.array_equal(single, at_rest)  # the huge value was used, not dropped


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_a_non_finite_value_is_found_wherever_it_is(wam, value):
    for index in range(7):
        q = np.zeros(7)
        q[index] = value
        with pytest.raises(ValueError, match=rf"wam7_gravity: q\[{index}\] is {value!r}"):
            wam.gravity(q)
    for index in np.ndindex(3, 7):
        q = np.zeros((3, 7))
        q[index] = value
        with pytest.raises(ValueError, match=rf"wam7_gravity: q\[{index[0]}, {index[1]}\] is {value!r}"):
            wam.gravity(q)


def test_the_first_non_finite_state_of_a_batch_is_named_whatever_the_threads(wam):
    q, qd, qdd = (np.zeros((300, 7)) for _ in range(3))
    q[170, 1], qd[150, 6], qdd[150, 2], qdd[299, 0] = np.nan, np.inf, np.nan, np.nan
    for threads in (1, 2, 3):
        with pytest.raises(ValueError, match=r"wam7_inverse_dynamics: qd\[150, 6\] is inf; inputs must be finite"):
            wam.inverse_dynamics(q, qd, qdd, threads=threads)
    last = np.zeros((300, 7))
    last[299, 0] = np.nan
    with pytest.raises(ValueError, match=r"qdd\[299, 0\] is nan"):
        wam.inverse_dynamics(np.zeros((300, 7)), np.zeros(7), last, threads=2)


def test_bad_out_arrays_get_clear_errors(wam):
    q = np.zeros((3, 7))
    cases = [
        (TypeError, r"wam7_gravity: out \(G\) must be a numpy array of shape \(3, 7\), got list", [0.0] * 21),
        (ValueError, r"wam7_gravity: out \(G\) must have shape \(3, 7\), got \(7,\)", np.zeros(7)),
        (TypeError, r"out \(G\) must be a writable, C-contiguous, aligned float64 array, got dtype float32",
         np.zeros((3, 7), np.float32)),
        (TypeError, r"out \(G\) must be .* got dtype float64, not C-contiguous", np.zeros((7, 3)).T),
        (TypeError, r"out \(G\) must be .* got dtype float64, read-only", np.zeros((3, 7))),
        (ValueError, r"wam7_gravity: out \(G\) shares memory with q", q),
    ]
    cases[4][2].flags.writeable = False
    for error, message, out in cases:
        with pytest.raises(error, match=message):
            wam.gravity(q, out=out)


def test_bound_calls_and_addresses_reach_the_same_c_function(wam):
    q, qd, qdd = (np.array(x) for x in batch_inputs(wam, "inverse_dynamics", 1, seed=5))
    tau = np.zeros((1, 7))  # any shape holding one state
    wam.bind("inverse_dynamics", q=q, qd=qd, qdd=qdd, tau=tau)()
    expected = wam.inverse_dynamics(q[0], qd[0], qdd[0])
    np.testing.assert_array_equal(tau[0], expected)
    doubles = ctypes.POINTER(ctypes.c_double)
    function = ctypes.CFUNCTYPE(None, doubles, doubles, doubles, doubles)(wam.address("inverse_dynamics"))
    direct = np.zeros(7)
    function(*(np.ascontiguousarray(x[0]).ctypes.data_as(doubles) for x in (q, qd, qdd)), direct.ctypes.data_as(doubles))
    np.testing.assert_array_equal(direct, expected)


TOY_HEADER = """#ifndef TOY_DYNAMICS_H
#define TOY_DYNAMICS_H
void toy_split(const double *x, double *y, double *Z, const double *p);
void toy_split_matrix(const double *x, double *Z);
#endif
"""
TOY_SOURCES = {"toy_dynamics.c": """#include "toy_dynamics.h"
void toy_split(const double *x, double *y, double *Z, const double *p)
{
    int i;
    for (i = 0; i < 3; i++) {
        y[i] = p[0] * x[i];
    }
    toy_split_matrix(x, Z);
}
""", "toy_matrix.c": """#include "toy_dynamics.h"
void toy_split_matrix(const double *x, double *Z)
{
    int i, j;
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 2; j++) {
            Z[3 * j + i] = x[i] + j;
        }
    }
}
"""}


def test_any_function_the_manifest_lists_is_wrapped(tmp_path):
    """A hand-written folder with one function of two outputs (one a 2 x 3 matrix) and p, its
    code in the two sources the manifest lists."""
    folder = tmp_path / "toy"
    folder.mkdir()
    (folder / "toy_dynamics.h").write_text(TOY_HEADER)
    for file, text in TOY_SOURCES.items():
        (folder / file).write_text(text)
    parameters = [{"name": "x", "direction": "in", "shape": [3]}, {"name": "y", "direction": "out", "shape": [3]},
                  {"name": "Z", "direction": "out", "shape": [2, 3]}, {"name": "p", "direction": "in", "shape": [1]}]
    manifest = {"name": "toy", "ndof": 3, "runtime_parameters": False,
                "functions": {"split": {"symbol": "toy_split", "parameters": parameters}}, "sources": list(TOY_SOURCES)}
    (folder / "manifest.json").write_text(json.dumps(manifest))
    toy = CompiledDynamics.load(folder, build_dir=tmp_path / "build")
    x = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    y, z = toy.split(x, [2.0])
    np.testing.assert_array_equal(y, 2.0 * x)
    np.testing.assert_array_equal(z, np.stack([np.stack([row, row + 1.0]) for row in x]))
    outs = (np.empty(3), np.empty((2, 3)))
    assert toy.split(x[0], [2.0], out=outs) == outs
    np.testing.assert_array_equal(outs[1], z[0])
    with pytest.raises(TypeError, match="toy_split: out must be a tuple of 2 arrays"):
        toy.split(x[0], [2.0], out=outs[0])
    buffer = np.empty(9)
    with pytest.raises(ValueError, match=r"out \(Z\) shares memory with y"):
        toy.split(x[0], [2.0], out=(buffer[:3], buffer[:6].reshape(2, 3)))


def test_a_missing_folder_is_named_with_the_command_that_writes_it(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nowhere/manifest.json: missing; write the folder with `python -m gen nowhere`"):
        CompiledDynamics.load(tmp_path / "nowhere", build_dir=tmp_path / "build")


@pytest.mark.parametrize("key", ["functions", "sources"])
def test_a_manifest_without_functions_or_sources_is_refused(key, tmp_path):
    folder = tmp_path / "planar1"
    shutil.copytree(GENERATED_DIR / "planar1", folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    del manifest[key]
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=rf"manifest.json: {key}: missing \(written by an older generator"):
        CompiledDynamics.load(folder, build_dir=tmp_path / "build")


def test_missing_python_headers_are_named(tmp_path, monkeypatch):
    from wamrc.dynamics import compiled

    monkeypatch.setattr(compiled.sysconfig, "get_paths", lambda: {"include": str(tmp_path)})
    with pytest.raises(compiled.CompileError, match=r"Python.h: missing; .* python3-dev"):
        CompiledDynamics.load(GENERATED_DIR / "planar1", build_dir=tmp_path / "build")


def test_a_single_precision_folder_is_refused(tmp_path):
    from gen.emit import emit
    from gen.model import build_model

    folder = emit(build_model(load("planar1")), tmp_path, precision="float")
    with pytest.raises(ValueError, match=r"manifest.json: precision: 'float', but the Python API calls double"):
        CompiledDynamics.load(folder, build_dir=tmp_path / "build")
