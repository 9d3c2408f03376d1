"""Long functions emitted as parts (gen.emit.split) in translation units of bounded size
(gen.emit.units): bounded C functions, the same statements in the same order, and results
bit-identical to one C function per quantity in one unit per group, under gcc and clang with
the strict flags. No timing here: compile time and memory are `python -m gen.bench`'s scale
table."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gen import base_frame
from gen.bench_models import synthetic_robot_file
from gen.emit import write_generated
from gen.emit.c_code import MAX_STATEMENTS
from gen.emit.units import MAX_UNIT_STATEMENTS, group_of
from gen.emit.instructions import Statement
from gen.emit.split import split
from gen.model import EXTENSIONS, INPUT_NAMES, QUANTITIES, TERMS, SymbolicModel, build_model
from gen.robot import load
from wamrc.dynamics.compiled import STRICT_FLAGS, CompiledDynamics

REPOSITORY = Path(__file__).resolve().parent.parent
PRISMATIC = REPOSITORY / "tests" / "robots" / "prismatic_modified.toml"
INPUTS = INPUT_NAMES
# bit-for-bit: no contraction into fused multiply-adds, whatever the compiler's default
EXACT_FLAGS = ("-O2", "-ffp-contract=off")
TRANSFER = re.compile(r"^(w\d+ = work\[\d+\];|work\[\d+\] = w\d+;)$")
PROLOGUE = re.compile(r"^(angle\[\d+\] = .*;|\w+_sincos\(\d+, angle, sine, cosine\);)$")  # gen.emit.trig
LITERAL = re.compile(r"^w\d+ = [-0-9.e]+;$")


def chain(ndof: int, folder: Path) -> Path:
    path = folder / f"chain{ndof}.toml"
    path.write_text(synthetic_robot_file(ndof))
    return path


def generate(model, folder: Path, max_statements: int | None, max_unit_statements: int | None = None) -> Path:
    folder.mkdir(parents=True)
    write_generated(model, folder, max_statements=max_statements, max_unit_statements=max_unit_statements)
    return folder


def sources(folder: Path) -> dict[str, str]:
    """File name -> text of the folder's dynamics sources (its manifest's `sources`)."""
    return {file: (folder / file).read_text() for file in json.loads((folder / "manifest.json").read_text())["sources"]}


def thesis_quantities(model: SymbolicModel) -> SymbolicModel:
    """The model with M, V, G and tau only: the long chains' Coriolis matrix and regressors, in
    one C function each, would take gcc minutes (the superlinear cost the parts avoid)."""
    return dataclasses.replace(model, functions={quantity: model.functions[quantity] for quantity in QUANTITIES})


def c_functions(source: str) -> dict[str, list[str]]:
    """Name -> statements (declarations left out) of every function defined in an emitted .c
    but the trig helper NAME_sincos (defined in every unit that calls it)."""
    pattern = re.compile(r"^(?:static )?(?:\w+_NOINLINE )?void (\w+)\([^;]*?\)\n\{\n(.*?)^\}$", re.MULTILINE | re.DOTALL)
    return {name: [line.strip() for line in body.splitlines() if not line.strip().startswith("double ")]
            for name, body in pattern.findall(source) if not name.endswith("_sincos")}


def bits(values: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("robot_file, runtime_parameters, max_statements, max_unit_statements", [
    ("wam7", False, 40, 1500), ("wam7", True, 40, 1500), (PRISMATIC, True, 25, 300),
    ("chain24", False, MAX_STATEMENTS // 4, MAX_UNIT_STATEMENTS),
], ids=["wam7", "wam7_params", "prismatic_modified_params", "chain24"])
def test_split_c_equals_one_function_per_quantity_to_the_last_bit(robot_file, runtime_parameters, max_statements,
                                                                   max_unit_statements, tmp_path):
    path = chain(24, tmp_path) if robot_file == "chain24" else robot_file
    robot = load(path)
    model = build_model(robot, runtime_parameters=runtime_parameters)
    model = thesis_quantities(model) if robot_file == "chain24" else model
    whole = generate(model, tmp_path / "whole" / model.name, None)
    parts = generate(model, tmp_path / "parts" / model.name, max_statements, max_unit_statements)
    assert f"{model.name}_inverse_dynamics_part1(" in "".join(sources(parts).values())
    assert all("_part" not in text for text in sources(whole).values())
    if robot_file != "chain24":  # the units continue in further files, parts called across them
        assert len(sources(parts)) > len(sources(whole)) and f"{model.name}_dynamics_2.c" in sources(parts)
    one = CompiledDynamics.load(whole, build_dir=tmp_path / "build", cflags=EXACT_FLAGS)
    split_up = CompiledDynamics.load(parts, build_dir=tmp_path / "build", cflags=EXACT_FLAGS)
    rng = np.random.default_rng(7)
    nominal = np.array(robot.standard_parameters())
    for _ in range(20):
        state = {name: rng.uniform(-3.0, 3.0, robot.ndof) for name in ("q", "qd", "qdd", "tau")}
        p = (nominal * rng.uniform(0.8, 1.2, nominal.size),) if runtime_parameters else ()
        for quantity in model.functions:
            inputs = [state[name] for name in INPUTS[quantity]]
            taken = p if "p" in one.kernels[quantity].inputs else ()
            expected, actual = (getattr(dynamics, quantity)(*inputs, *taken) for dynamics in (one, split_up))
            for value, other in zip(*((v,) if isinstance(v, np.ndarray) else v for v in (actual, expected))):
                np.testing.assert_array_equal(bits(value), bits(other))


def test_no_c_function_of_a_48_dof_chain_exceeds_the_limit_and_the_statements_are_unchanged(tmp_path, monkeypatch):
    """Every C function holds at most `limit` statements (the values passed between parts
    included); with the transfers and re-written literals left out, the parts of each quantity
    hold the one-function statements, in the same order; work slots are reused. (M straight-line,
    not in its base-frame form: tens of thousands of statements in one function.)"""
    monkeypatch.setattr(base_frame, "LOOP_FROM", {})
    limit = 1000
    model = thesis_quantities(build_model(load(chain(48, tmp_path))))
    whole = c_functions((generate(model, tmp_path / "whole", None) / "chain48_dynamics.c").read_text())
    source = (generate(model, tmp_path / "parts", limit) / "chain48_dynamics.c").read_text()
    functions = c_functions(source)
    assert max(map(len, functions.values())) <= limit
    assert max(map(len, whole.values())) > 20 * limit
    for quantity in QUANTITIES:
        name = f"chain48_{quantity}"
        calls = [line for line in functions[name] if not PROLOGUE.match(line)]
        parts = [re.fullmatch(rf"({name}_part\d+)\((?:\w+, )*\w+\);", call).group(1) for call in calls]
        assert parts == [f"{name}_part{k}" for k in range(len(parts))] and len(parts) > 1
        statements = [line for part in parts for line in functions[part] if not TRANSFER.match(line)]
        assert [line for line in statements if not LITERAL.match(line)] == [
            line for line in whole[name] if not (LITERAL.match(line) or PROLOGUE.match(line))]
    mass_matrix_parts = [lines for name, lines in functions.items() if name.startswith("chain48_mass_matrix_part")]
    stored = sum(line.startswith("work[") for lines in mass_matrix_parts for line in lines)
    work_size = int(re.search(r"^void chain48_mass_matrix\(.*?\n\{\n    double work\[(\d+)\];", source,
                              re.MULTILINE | re.DOTALL).group(1))
    assert len(mass_matrix_parts) > 20 and work_size < stored


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
def test_split_c_compiles_under_the_strict_flags(compiler, tmp_path):
    """Also with -Wmissing-prototypes: a part another unit calls is declared before its definition."""
    model = build_model(load("wam7"), runtime_parameters=True)
    folder = generate(model, tmp_path / "wam7_params", 40, 1500)
    subprocess.run([compiler, *STRICT_FLAGS, "-Wmissing-prototypes", "-O2", "-o", tmp_path / "library.so",
                    *(folder / file for file in sources(folder)), "-lm"], check=True, capture_output=True, text=True)


def test_every_unit_but_the_last_of_a_group_is_filled_to_the_limit_and_the_parts_are_unchanged(tmp_path):
    """Units of at most max_unit_statements statements (whole parts), each but the last of a
    group filled to within a part of the limit; together they define the parts of one unit per
    group, each once; each public function is defined after its last part."""
    model = build_model(load("wam7"))
    whole = generate(model, tmp_path / "whole", 40)
    split_up = generate(model, tmp_path / "units", 40, 1500)
    files = list(sources(split_up))
    assert files[:2] == ["wam7_dynamics.c", "wam7_dynamics_2.c"] and len(files) > 8
    functions = {file: c_functions(text) for file, text in sources(split_up).items()}
    groups: dict[str, list[int]] = {}
    for file, defined in functions.items():
        size = sum(len(body) for name, body in defined.items() if "_part" in name)
        groups.setdefault(re.sub(r"_\d+$", "", file.removesuffix(".c")), []).append(size)
    assert list(groups) == [f"wam7_{base}" for base in ("dynamics", "coriolis_matrix", "regressor", "base_regressor",
                                                         "forward_dynamics", "derivatives", "kinematics")]
    for sizes in groups.values():
        assert len(sizes) > 1 and all(1500 - 40 <= size <= 1500 for size in sizes[:-1]) and 0 < sizes[-1] <= 1500
    merged = {name: body for defined in functions.values() for name, body in defined.items()}
    assert sum(map(len, functions.values())) == len(merged)
    assert merged == {name: body for text in sources(whole).values() for name, body in c_functions(text).items()}
    for quantity in model.functions:
        part = re.compile(rf"wam7_{quantity}_part\d+")
        last_part = [file for file in files if any(part.fullmatch(name) for name in functions[file])][-1]
        assert f"wam7_{quantity}" in functions[last_part]


def test_the_shipped_robots_keep_one_c_function_per_quantity():
    """The thesis' quantities of every shipped robot are C functions of NAME_dynamics.c; the
    Coriolis matrix and the regressors each in a unit of its own, as are the forward dynamics,
    the derivatives and the kinematics (units of their groups, gen.emit.units.GROUPS); a function
    longer than the split threshold has `static` parts NAME_QUANTITY_partK beside it."""
    for manifest in sorted((REPOSITORY / "generated").glob("*/manifest.json")):
        folder, name = manifest.parent, manifest.parent.name
        functions = json.loads(manifest.read_text())["functions"]
        texts = sources(folder)
        emitted = [quantity for quantity in (*QUANTITIES, *TERMS, *EXTENSIONS) if quantity in functions]
        assert list(texts) == [f"{name}_{group}.c" for group in dict.fromkeys(map(group_of, emitted))]
        assert list(texts)[:4] == [f"{name}_dynamics.c"] + [f"{name}_{q}.c" for q in TERMS[:3]]
        core = c_functions(texts[f"{name}_dynamics.c"])
        assert all(f"{name}_{quantity}" in core for quantity in QUANTITIES), folder
        names = [function for text in texts.values() for function in c_functions(text)]
        parts = [function for function in names if re.search(r"_part\d+$", function)]
        assert sorted(set(names) - set(parts)) == sorted(f"{name}_{q}" for q in functions)
        assert {re.sub(r"_part\d+$", "", part) for part in parts} <= {f"{name}_{q}" for q in functions}


def test_a_value_used_by_several_later_parts_is_stored_once_and_loaded_where_read():
    """w0 = x[0] is read in parts 1 and 3 (not 2): stored once, loaded in each; the literal w1
    is written again in each part that reads it, and not at all in part 0, which does not."""
    statements = [
        Statement("w0 = x[0];", writes=0, array="x"),
        Statement("w1 = 2.5;", writes=1, constant=True),
        Statement("w2 = w0 * w1;", reads=(0, 1), writes=2),
        Statement("y[0] = w2;", reads=(2,), array="y"),
        Statement("w3 = w1 + w1;", reads=(1, 1), writes=3),
        Statement("y[1] = w3;", reads=(3,), array="y"),
        Statement("w4 = w0 - w1;", reads=(0, 1), writes=4),
        Statement("y[2] = w4;", reads=(4,), array="y"),
    ]
    parts, work_size = split(statements, 4)
    assert [part.statements for part in parts] == [
        ("w0 = x[0];", "work[0] = w0;"),
        ("w0 = work[0];", "w1 = 2.5;", "w2 = w0 * w1;", "y[0] = w2;"),
        ("w1 = 2.5;", "w3 = w1 + w1;", "y[1] = w3;"),
        ("w0 = work[0];", "w1 = 2.5;", "w4 = w0 - w1;", "y[2] = w4;"),
    ]
    assert [part.arrays for part in parts] == [("x", "work"), ("work", "y"), ("y",), ("work", "y")]
    assert [part.registers for part in parts] == [("w0",), ("w0", "w1", "w2"), ("w1", "w3"), ("w0", "w1", "w4")]
    assert work_size == 1
    assert split(statements, None) == split(statements, len(statements))
    assert len(split(statements, None)[0]) == 1
    with pytest.raises(ValueError, match="at least 4"):
        split(statements, 3)
