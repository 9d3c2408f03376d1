"""The run-time binding to the generated C: a generated folder's dynamics sources (the manifest's
`sources`: NAME_dynamics.c, NAME_regressor.c, ...) and a small CPython extension around its
functions (wamrc/dynamics/extension.c) are compiled together into one module (cached by content hash in the per-user cache, gen.cache) whose functions take and
return numpy arrays, one state or a batch of states at a time.

    dynamics = CompiledDynamics.load("generated/wam7")
    tau = dynamics.inverse_dynamics(q, qd, qdd)           # (7,) each -> a new (7,) array
    dynamics.mass_matrix(q, out=M)                        # into a preallocated (7, 7) array
    taus = dynamics.inverse_dynamics(qs, qds, qdds)       # (N, 7) each -> (N, 7), looped in C
    Ms = dynamics.mass_matrix(qs, threads=2)              # (N, 7, 7), the batch split over 2 threads
    step = dynamics.bind("inverse_dynamics", q=q, qd=qd, qdd=qdd, tau=tau)
    q[:] = ...; step()                                    # arguments fixed once
    dynamics.address("inverse_dynamics")                  # the C function, for C callers

The functions are those the folder's manifest lists (`functions`: C symbol, parameters with
direction and shape), whatever they are. With run-time parameters (generated/NAME_params)
every call takes p as well (10 per link, the order of Robot.standard_parameters()), after the
state or as p=. The rules of a call (shapes, batches, out=, conversion, finiteness) are in
extension.c's header comment.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from gen.cache import cache_dir

GENERATED_DIR = Path("generated")
"""generated/ of the working directory, where `python -m gen` writes by default
(gen.__main__.GENERATED_DIR, not imported: it would load the generator) and the runtime looks."""
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fPIC", "-shared")
EXTENSION_SOURCE = Path(__file__).with_name("extension.c")
MAX_PARAMETERS = 8  # extension.c's MAX_PARAMETERS and MAX_CORE_DIMS
MAX_CORE_DIMS = 3  # T_links: (N, 4, 4)


class CompileError(RuntimeError):
    """The C compiler rejected a generated file (the message carries its diagnostics)."""


Kernel = Callable[..., np.ndarray]
"""One compiled function (extension.c's Kernel): kernel(*inputs, out=None, threads=1), with the
attributes symbol, inputs, outputs, shapes and address."""


class CompiledDynamics:
    """The generated functions of one robot, compiled into a CPython extension. Each is an
    attribute named after its quantity (mass_matrix, coriolis, gravity, inverse_dynamics, and
    whatever else the manifest lists), and in `kernels`. A call keeps no state, so one instance
    may be shared between threads."""

    def __init__(self, name: str, ndof: int, runtime_parameters: bool, library_path: Path,
                 kernels: dict[str, Kernel]):
        self.name, self.ndof, self.runtime_parameters = name, ndof, runtime_parameters
        self.library_path = library_path
        self.kernels = kernels
        for quantity, kernel in kernels.items():
            setattr(self, quantity, kernel)  # an instance attribute: no Python frame per call

    @classmethod
    def load(
        cls,
        folder: str | Path,
        build_dir: str | Path | None = None,
        cflags: Sequence[str] = ("-O2",),
    ) -> "CompiledDynamics":
        """Compile (or reuse the cached build of) a generated folder: a path, or the name of a
        folder under ./generated/. The module is cached in build_dir (default: compiled/ of the
        per-user cache, gen.cache) under a hash of the sources, the compiler, the flags and the
        Python and numpy it is built for."""
        folder = Path(folder)
        if not folder.is_dir() and len(folder.parts) == 1:
            folder = GENERATED_DIR / folder
        manifest = read_manifest(folder)
        name = manifest["name"]
        library = compile_library(folder, manifest, Path(build_dir) if build_dir else cache_dir("compiled"),
                                  tuple(cflags))
        module = import_extension(library, module_name(name))
        return cls(name, manifest["ndof"], manifest["runtime_parameters"], library, dict(module.functions))

    @property
    def nparams(self) -> int:
        """Length of p (10 standard parameters per link, then the drive parameters of a drive
        model); 0 without run-time parameters."""
        return next((int(np.prod(kernel.shapes["p"])) for kernel in self.kernels.values() if "p" in kernel.shapes), 0)

    def address(self, quantity: str) -> int:
        """The C function pointer of `quantity`, for C code that calls it directly."""
        return self.kernels[quantity].address

    def size(self, argument: str) -> int:
        """Number of doubles of a C argument of one state (M is ndof * ndof, row-major)."""
        for kernel in self.kernels.values():
            if argument in kernel.shapes:
                return int(np.prod(kernel.shapes[argument]))
        raise KeyError(f"{self.name}: no function takes an argument {argument!r}")

    def parameters(self, quantity: str) -> tuple[str, ...]:
        """C argument names of `quantity` in call order."""
        return tuple(self.kernels[quantity].shapes)

    def bind(self, quantity: str, **arrays: np.ndarray) -> Callable[[], np.ndarray]:
        """A zero-argument call of the C function on fixed arrays (keyword per C argument:
        q, qd, qdd, p, M, V, G, tau), each a C-contiguous float64 array holding one state
        (any shape of that size). Update the inputs in place (q[:] = ...) and call; every call
        is checked as any other (finite inputs)."""
        kernel = self.kernels[quantity]
        names = self.parameters(quantity)
        if set(arrays) != set(names):
            raise TypeError(f"{quantity} takes arrays {list(names)}, got {sorted(arrays)}")
        views = {name: self._view(name, arrays[name], kernel.shapes[name], writable=name in kernel.outputs)
                 for name in names}
        outputs = tuple(views[name] for name in kernel.outputs)
        return functools.partial(kernel, *(views[name] for name in kernel.inputs),
                                 out=outputs[0] if len(outputs) == 1 else outputs)

    @staticmethod
    def _view(name: str, array: np.ndarray, shape: tuple[int, ...], writable: bool) -> np.ndarray:
        if not isinstance(array, np.ndarray) or array.dtype != np.float64 or not array.flags.c_contiguous:
            raise TypeError(f"{name} must be a C-contiguous float64 numpy array")
        if array.size != np.prod(shape):
            raise ValueError(f"{name} must hold {np.prod(shape)} doubles, got shape {array.shape}")
        if writable and not array.flags.writeable:
            raise ValueError(f"{name} must be writable")
        return array.reshape(shape)  # a view: the caller's updates reach the call


def read_manifest(folder: Path) -> dict:
    """folder/manifest.json, with its `functions` (the C prototypes) checked to be what
    extension.c can wrap and its `sources` (the C files defining them) present."""
    path = folder / "manifest.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing; write the folder with `python -m gen {folder.name}` "
                                f"(or `python -m gen ROBOT --out DIR`)")
    manifest = json.loads(path.read_text())
    if manifest.get("precision", "double") != "double":
        raise ValueError(f"{path}: precision: {manifest['precision']!r}, but the Python API calls double-precision "
                         f"code (generate the folder without --precision)")
    functions = manifest.get("functions")
    if not isinstance(functions, dict) or not functions:
        raise ValueError(f"{path}: functions: missing (written by an older generator; regenerate with "
                         f"`python -m gen`)")
    sources = manifest.get("sources")
    if not isinstance(sources, list) or not sources:
        raise ValueError(f"{path}: sources: missing (written by an older generator; regenerate with "
                         f"`python -m gen`)")
    for quantity, function in functions.items():
        parameters = function["parameters"]
        if len(parameters) > MAX_PARAMETERS or not all(1 <= len(p["shape"]) <= MAX_CORE_DIMS for p in parameters):
            raise ValueError(f"{path}: functions.{quantity}: at most {MAX_PARAMETERS} parameters of "
                             f"1 to {MAX_CORE_DIMS} dimensions can be wrapped")
    return manifest


def module_name(name: str) -> str:
    """The extension module's name (its PyInit_ symbol) for the generated prefix NAME."""
    return f"_{name}_dynamics"


def module_source(name: str, functions: dict[str, dict]) -> str:
    """The C source of NAME's extension module: extension.c, then the generated NAME_dynamics.h,
    then per function a trampoline calling it with its prototype's arguments and its
    FunctionSpec (extension.c) built from the manifest's `functions`; the functions themselves
    are the folder's sources, compiled beside it (`compile_library`)."""
    lines = [f"/* The CPython extension of {name}_dynamics.h (wamrc.dynamics.compiled.module_source). */",
             '#include "extension.c"', f'#include "{name}_dynamics.h"', ""]
    specs = []
    for quantity, function in functions.items():
        symbol, parameters = function["symbol"], function["parameters"]
        arguments = ", ".join(f"a[{k}]" for k in range(len(parameters)))
        lines.append(f"static void call_{symbol}(double *const *a) {{ {symbol}({arguments}); }}")
        described = ", ".join(
            f'{{"{p["name"]}", {int(p["direction"] == "out")}, {len(p["shape"])}, {{{", ".join(map(str, p["shape"]))}}}}}'
            for p in parameters)
        specs.append(f'    {{"{quantity}", "{symbol}", call_{symbol}, (void (*)(void)){symbol}, '
                     f'{len(parameters)}, {{{described}}}}},')
    module = module_name(name)
    lines += ["", "static const FunctionSpec FUNCTIONS[] = {", *specs, "};", "",
              f"PyMODINIT_FUNC PyInit_{module}(void);", "",
              f"PyMODINIT_FUNC PyInit_{module}(void)", "{",
              f'    return create_module("{module}", FUNCTIONS, (int)(sizeof FUNCTIONS / sizeof FUNCTIONS[0]));',
              "}", ""]
    return "\n".join(lines)


def compile_library(folder: Path, manifest: dict, build_dir: Path, cflags: tuple[str, ...]) -> Path:
    """Compile the folder's dynamics sources (the manifest's `sources`) with its extension module
    (`module_source`) into build_dir (`build_library`); Python's and numpy's headers are system
    headers (-isystem), so the strict flags judge the generated code and extension.c only."""
    name = manifest["name"]
    sources = tuple(folder / file for file in manifest["sources"])
    python_headers, numpy_headers = sysconfig.get_paths()["include"], np.get_include()
    if not (Path(python_headers) / "Python.h").is_file():
        raise CompileError(f"{python_headers}: Python.h: missing; the compiled dynamics need Python's C headers "
                           f"(the Python development package, e.g. python3-dev)")
    interpreter = "\0".join([sys.version, sysconfig.get_config_var("EXT_SUFFIX") or "", np.__version__])
    with tempfile.TemporaryDirectory(prefix="wamrc-module-") as scratch:
        source = Path(scratch) / f"{name}_module.c"
        source.write_text(module_source(name, manifest["functions"]))
        return build_library(
            source, build_dir, (*cflags, "-pthread"),
            search=("-I", str(folder), "-I", str(EXTENSION_SOURCE.parent),
                    "-isystem", python_headers, "-isystem", numpy_headers),
            inputs=((folder / f"{name}_dynamics.h").read_bytes(), EXTENSION_SOURCE.read_bytes(), interpreter.encode()),
            also=sources,
        )


def import_extension(library: Path, name: str):
    """Import the compiled module from its file (it is not on sys.path, nor put in sys.modules)."""
    loader = importlib.machinery.ExtensionFileLoader(name, str(library))
    spec = importlib.util.spec_from_file_location(name, library, loader=loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def build_library(source: Path, build_dir: Path, flags: Sequence[str] = ("-O2",), *,
                  search: Sequence[str] = (), inputs: Sequence[bytes] = (),
                  also: Sequence[Path] = ()) -> Path:
    """Compile `source` (and the sources `also`) with the strict flags and `flags` into
    build_dir/STEM_HASH.so, reusing a library built from the same sources, `inputs` (what else the
    build reads: headers, library versions), compiler and flags; `search` holds the -I / -isystem
    arguments. The library is renamed into place, so concurrent test workers never load a
    half-written file."""
    compiler = os.environ.get("CC", "cc")
    command = [compiler, *STRICT_FLAGS, *flags]
    digest = hashlib.sha256()
    for part in (source.read_bytes(), *(path.read_bytes() for path in also), *inputs, "\0".join(command).encode()):
        digest.update(hashlib.sha256(part).digest())
    library = build_dir / f"{source.stem}_{digest.hexdigest()[:16]}.so"
    if library.is_file():
        return library
    build_dir.mkdir(parents=True, exist_ok=True)
    handle, partial = tempfile.mkstemp(prefix=f".{library.name}.", dir=build_dir)
    os.close(handle)
    try:
        result = subprocess.run(
            [*command, *search, "-o", partial, str(source), *map(str, also), "-lm"], capture_output=True, text=True,
        )
        if result.returncode != 0:
            raise CompileError(f"{' '.join(command)} {source}: exit {result.returncode}\n{result.stderr}")
        os.replace(partial, library)
    finally:
        if os.path.exists(partial):
            os.remove(partial)
    return library
