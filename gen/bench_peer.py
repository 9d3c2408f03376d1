"""The code-generation peer of `python -m gen.bench`: Pinocchio's own generated code.

gen/bench_pinocchio_casadi.cpp runs Pinocchio's algorithms (rnea, crba, nonLinearEffects with
and without gravity, computeGeneralizedGravity, computeCoriolisMatrix,
computeJointTorqueRegressor) on casadi::SX symbols, the model cast with model.cast<casadi::SX>(),
each graph turned into a Function with CasADi's common-subexpression elimination and emitted as
C by casadi::CodeGenerator. That C is compiled with the flags of the project's C
(gen.bench_build.OPTIMISATION) and linked into the same harness (gen/bench_harness.c, side
"peer"), beside Pinocchio's library and the project's C. The generator itself (Pinocchio's
headers and CasADi, minutes to compile) is built once and cached like Pinocchio's object.
"""

from __future__ import annotations

import re
from pathlib import Path

from gen.bench_build import OPTIMISATION, cached_build, pinocchio_flags, pinocchio_prefix, run

PEER_CPP = Path(__file__).resolve().parent / "bench_pinocchio_casadi.cpp"
PEER_QUANTITIES = ("inverse_dynamics", "mass_matrix", "coriolis", "gravity", "bias", "coriolis_matrix", "regressor")
"""The functions the peer emits (peer_QUANTITY), in the harness' names."""


def peer_generator(build_dir: Path) -> Path:
    """The generator executable (gen/bench_pinocchio_casadi.cpp), compiled once and cached."""
    import casadi
    import pinocchio

    casadi_dir = Path(casadi.__file__).resolve().parent
    lib = pinocchio_prefix() / "lib"
    flags = [*pinocchio_flags(["-O2", "-DNDEBUG"]), f"-I{casadi_dir / 'include'}"]
    link = [f"-L{casadi_dir}", f"-Wl,-rpath,{casadi_dir}", "-lcasadi", f"-L{lib}", f"-Wl,-rpath,{lib}",
            "-lboost_serialization"]
    return cached_build("pinocchio-casadi", PEER_CPP, flags, build_dir, [pinocchio.__version__, casadi.__version__],
                        link)


def peer_object(generator: Path, model_text: Path, folder: Path) -> tuple[Path, dict[str, dict[str, int]]]:
    """Generate the peer's C of one Pinocchio model (saved with Model.saveToText) into
    folder/peer.c and compile it like the project's C; the object file and the operation counts
    of its functions (`peer_operations`)."""
    source, target = folder / "peer.c", folder / "peer.o"
    run([generator, model_text, source])
    run(["cc", "-std=c99", *OPTIMISATION, "-c", source, "-o", target])
    return target, peer_operations(source.read_text())


_OPERATION = re.compile(r"=\(a\d+([*+/-])a\d+\);|=\((-)a\d+\);|=\((2\.)\*a\d+\);|=(casadi_sq|sin|cos)\(")
_CATEGORY = {"*": "mul", "+": "add", "-": "add", "/": "div", "-a": "neg", "2.": "add", "casadi_sq": "mul",
             "sin": "sin", "cos": "cos"}


def peer_operations(source: str) -> dict[str, dict[str, int]]:
    """The operation counts of each peer_QUANTITY of the peer's C, in gen.opcount's convention,
    read off CasADi's code generator output (one operation per statement: `a3=(a1*a2);`,
    `a4=(-a3);`, `a5=(2.*a4);`, `a6=casadi_sq(a5);`, `a7=sin(a6);`)."""
    counts = {}
    for name, body in re.findall(r"/\* peer_(\w+):\(.*?\*/\n(static int casadi_f\d+\(.*?\n})", source, re.DOTALL):
        found = dict.fromkeys(("mul", "add", "neg", "div", "sin", "cos"), 0)
        for binary, negation, twice, call in _OPERATION.findall(body):
            found[_CATEGORY[binary or ("-a" if negation else "") or twice or call]] += 1
        counts[name] = found
    return counts
