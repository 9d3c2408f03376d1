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


def peer_object(generator: Path, model_text: Path, folder: Path) -> Path:
    """Generate the peer's C of one Pinocchio model (saved with Model.saveToText) into
    folder/peer.c and compile it like the project's C; the object file."""
    source, target = folder / "peer.c", folder / "peer.o"
    run([generator, model_text, source])
    run(["cc", "-std=c99", *OPTIMISATION, "-c", source, "-o", target])
    return target
