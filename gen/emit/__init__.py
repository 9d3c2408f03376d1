"""Emission, the last pipeline stage: a SymbolicModel -> generated/NAME/ with

- NAME_dynamics.h, NAME_dynamics.c and NAME_<term>.c: C99 from templates/ (gen.emit.c_code; each
  joint's sine and cosine computed once per call, gen.emit.trig; a large chain's M, C and Y as
  loops over base-frame factors, gen.base_frame and gen.emit.loops; a long function in parts of
  bounded size, gen.emit.split; the dynamics core in NAME_dynamics.c, each model term in a
  translation unit of its own, and a unit of bounded size, gen.emit.units),
- NAME_controller.h / NAME_controller.c: the CT / RC controller over them (gen.emit.controller),
- NAME_<quantity>.casadi: each CasADi Function, saved with Function.save,
- manifest.json, written last: generator version, robot-file hash, DOF, variant (derivation,
  drives, run-time parameters, precision), operation counts, the C prototype of every dynamics
  function (`functions`: symbol and parameters with direction and shape, what the runtime's
  Python extension is built from, and the .c files holding its code), the dynamics' C sources
  (`sources`, in order: every one is to be compiled), the parameter names (the regressor's
  columns), the base parameters as linear combinations of them, and the SHA-256 of every other file; no timestamps
  and sorted keys, so regenerating gives identical bytes,
swapped in atomically for the previous folder (gen.emit.folder).
"""

from __future__ import annotations

import hashlib
import json
import tempfile
from pathlib import Path
from typing import Sequence

import gen
from gen.emit.c_code import MAX_STATEMENTS, c_parameters, render
from gen.emit.controller import render_controller
from gen.emit.folder import compare_folders, replace_folder
from gen.emit.units import MAX_UNIT_STATEMENTS, source_files
from gen.model import EXTENSIONS, QUANTITIES, TERMS, SymbolicModel
from gen.opcount import count_operations

MANIFEST = "manifest.json"
DEFAULT_QUANTITIES = QUANTITIES + TERMS[:-1] + EXTENSIONS
"""The functions of a recursive-derivation folder without friction (of a robot with a regular M)."""


PRECISIONS = ("double", "float")
"""C precision of a generated folder; "float" folders are named NAME_float (C prefix NAME_float_)."""


def folder_name(model: SymbolicModel, precision: str = "double") -> str:
    """The folder and C prefix of `model` in `precision`: NAME, NAME_params, NAME_float, ..."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision: unknown value {precision!r} (expected one of {list(PRECISIONS)})")
    return model.name + ("_float" if precision == "float" else "")


def file_names(name: str, quantities: Sequence[str] = DEFAULT_QUANTITIES, sources: Sequence[str] | None = None) -> list[str]:
    """The files of generated/NAME holding `quantities` (default: a recursive-derivation folder
    without friction), in the order they are listed (headers and sources, .casadi, manifest);
    `sources`: the dynamics' .c files (default: one per unit group, gen.emit.units.source_files)."""
    sources = source_files(name, quantities) if sources is None else list(sources)
    return ([f"{name}_dynamics.h", *sources, f"{name}_controller.h", f"{name}_controller.c"]
            + [f"{name}_{q}.casadi" for q in quantities] + [MANIFEST])


def write_generated(model: SymbolicModel, directory: Path, precision: str = "double",
                    max_statements: int | None = MAX_STATEMENTS,
                    max_unit_statements: int | None = MAX_UNIT_STATEMENTS) -> None:
    """Write every generated file of `model` into the existing, empty `directory` (C in
    `precision`, functions of at most max_statements statements, gen.emit.split, None: one per
    quantity; translation units of at most max_unit_statements, gen.emit.units, None: one per
    group; the .casadi Functions are the model's own, double, in every folder)."""
    name = folder_name(model, precision)
    functions = model.functions
    for quantity, function in functions.items():
        if function.name() != f"{model.name}_{quantity}":
            raise ValueError(f"function {function.name()!r} should be named {model.name}_{quantity!r}")
    operations = {quantity: count_operations(function) for quantity, function in functions.items()}
    header, sources = render(name, model, operations, precision, max_statements, max_unit_statements)
    _write(directory / f"{name}_dynamics.h", header.encode())
    for unit, source in sources:
        _write(directory / unit.file, source.encode())
    controller_header, controller_source = render_controller(name, model, precision)
    _write(directory / f"{name}_controller.h", controller_header.encode())
    _write(directory / f"{name}_controller.c", controller_source.encode())
    for quantity, function in functions.items():
        function.save(str(directory / f"{name}_{quantity}.casadi"))
    files = {
        path.name: hashlib.sha256(path.read_bytes()).hexdigest() for path in sorted(directory.iterdir())
    }
    manifest = {
        "generator": {"name": "gen", "version": gen.__version__},
        "name": name,
        "robot": {"name": model.robot.name, "file": model.robot.source.name, "sha256": model.robot.sha256},
        "ndof": model.robot.ndof,
        "runtime_parameters": model.runtime_parameters,
        "derivation": model.derivation,
        "drives": model.drives,
        "precision": precision,
        "operations": operations,
        "parameters": list(model.parameter_names),
        "functions": {
            quantity: {"symbol": f"{name}_{quantity}", "parameters": c_parameters(function),
                       "sources": [unit.file for unit, _ in sources if quantity in unit.quantities]}
            for quantity, function in functions.items()
        },
        "sources": [unit.file for unit, _ in sources],
        "files": files,
    }
    if "friction" in functions:
        manifest["coulomb_width"] = model.robot.coulomb_width
    base = model.base
    if base is not None:
        manifest["base_parameters"] = {
            "count": base.count,
            "parameters": [{"expression": expression, "rule": rule, "terms": terms}
                           for expression, rule, terms in zip(base.expressions(), base.rules, base.terms())],
        }
    _write(directory / MANIFEST, (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode())


def _write(path: Path, data: bytes) -> None:
    """Every text file goes through here (tests substitute it to simulate a failing disk)."""
    path.write_bytes(data)


def emit(model: SymbolicModel, out_dir: Path, precision: str = "double") -> Path:
    """Generate out_dir/NAME atomically (gen.emit.folder: the previous folder survives any
    failure, and a replacement a killed run left unfinished is recovered first)."""
    target = Path(out_dir) / folder_name(model, precision)
    replace_folder(target, lambda staging: write_generated(model, staging, precision), is_complete)
    return target


def is_complete(folder: Path) -> bool:
    """True if `folder` holds a manifest.json (written last) listing files that are all there
    with the SHA-256 it records."""
    try:
        files = json.loads((folder / MANIFEST).read_text())["files"]
        return all(hashlib.sha256((folder / name).read_bytes()).hexdigest() == digest for name, digest in files.items())
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False


def check(model: SymbolicModel, out_dir: Path, precision: str = "double") -> list[str]:
    """Regenerate into a temporary folder and list the files of out_dir/NAME that differ."""
    with tempfile.TemporaryDirectory(prefix="gen-check-") as scratch:
        fresh = Path(scratch)
        write_generated(model, fresh, precision)
        return compare_folders(fresh, Path(out_dir) / folder_name(model, precision))
