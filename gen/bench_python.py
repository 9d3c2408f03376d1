"""The "from Python" table of `python -m gen.bench`: the compiled Python API
(wamrc.dynamics.compiled) against Pinocchio's Python binding and the CasADi Functions, for every
function of every robot, all in this one process (`python -m gen.bench --python-only`).

Per robot and function:
- ours: one call through the natural API (`dynamics.inverse_dynamics(q, qd, qdd)`, a new array
  returned), and with out=; the argument checks (shape, dtype, contiguity, finiteness) are in
  the figure, and `check` is what the finiteness check costs (against a build without it);
- batched: calls on N states in all, ns per state, on one thread and on two;
- Pinocchio: pin.rnea, crba, nonLinearEffects of a zero-gravity copy of the model (= V) and of
  the model (= V + G, our bias), computeGeneralizedGravity, computeCoriolisMatrix and computeJointTorqueRegressor on the model
  of the C table (gen.bench_models), one call, and a Python loop over the same N states
  (`for q, qd, qdd in states: pin.rnea(...)`); the regressors, whose parameters belong to
  different frames on the two sides, are checked as Y pi = tau;
- CasADi: the saved Function (NAME_QUANTITY.casadi) called on numpy arrays.
Single calls: best of R runs of C calls on one random state (timeit). Batched calls and
Pinocchio's loop go over the N states in CHUNK-state pieces, each timed R times, and the best
times of the pieces are summed: a time slice lost to another process spoils one short piece
of one run, not the whole measurement (on an idle machine this equals one call on all N
states); the sides take turns going first on a piece, which finds it out of cache. Before timing, ours, Pinocchio and CasADi are checked to agree on all the states.
"""

from __future__ import annotations

import argparse
import tempfile
import timeit
from pathlib import Path

import casadi as ca
import numpy as np

from gen.emit import emit
from gen.model import INPUT_NAMES, build_model
from gen.robot import ROBOTS_DIR, load

SINGLE_TARGET = 0.5  # ours / Pinocchio, every function
BATCHED_TARGET = ("wam7", "inverse_dynamics", 5.0, 5.0)  # Mstates/s on one thread, x Pinocchio's Python loop
AGREEMENT = 1e-10
CASADI_CHECKED = 10  # states checked against CasADi (~35 us per call)
CHUNK = 5000  # states per timed batched call or Pinocchio loop
PINOCCHIO_CALLS = {
    "mass_matrix": "pin.crba(model, data, q)",
    "coriolis": "pin.nonLinearEffects(free, free_data, q, qd)",
    "gravity": "pin.computeGeneralizedGravity(model, data, q)",
    "bias": "pin.nonLinearEffects(model, data, q, qd)",
    "inverse_dynamics": "pin.rnea(model, data, q, qd, qdd)",
    "coriolis_matrix": "pin.computeCoriolisMatrix(model, data, q, qd)",
    "regressor": "pin.computeJointTorqueRegressor(model, data, q, qd, qdd)",
}
QUANTITIES = tuple(PINOCCHIO_CALLS)
"""The functions of the table: those with a counterpart in Pinocchio."""
INPUTS = {quantity: INPUT_NAMES[quantity] for quantity in QUANTITIES}


def shipped_robots() -> list[str]:
    """The robots of gen/robots/."""
    return sorted(path.stem for path in ROBOTS_DIR.glob("*.toml"))


def _seconds(statement: str, namespace: dict, number: int) -> float:
    """Seconds per execution of `statement`, over `number` executions."""
    return timeit.timeit(statement, number=number, globals=namespace) / number


def relative_difference(ours: np.ndarray, reference: np.ndarray) -> float:
    """max over states of ||ours - reference||, relative to the largest ||reference|| (Frobenius
    for M; absolute if the quantity is zero everywhere, like V of one joint)."""
    axes = tuple(range(1, reference.ndim))
    scale = np.sqrt((reference ** 2).sum(axis=axes)).max()
    return float(np.sqrt(((ours - reference) ** 2).sum(axis=axes)).max() / (scale if scale > 0 else 1.0))


def time_robot(name: str, folder: Path, build_dir: Path | None, args: argparse.Namespace) -> list[dict]:
    """The table's rows of one robot, after the agreement check."""
    from wamrc.dynamics.compiled import CompiledDynamics

    robot = load(name)
    dynamics = CompiledDynamics.load(folder, build_dir=build_dir)
    unchecked = CompiledDynamics.load(folder, build_dir=build_dir, cflags=("-O2", "-DWAMRC_CHECK_FINITE=0"))
    rng = np.random.default_rng(sum(map(ord, robot.name)))
    states = {key: rng.uniform(-np.pi, np.pi, (args.python_states, robot.ndof)) for key in ("q", "qd", "qdd")}
    single = {key: value[0].copy() for key, value in states.items()}
    namespace: dict = {"dynamics": dynamics, "unchecked": unchecked, **single}
    casadi = {q: ca.Function.load(str(folder / f"{folder.name}_{q}.casadi")) for q in QUANTITIES}
    pinocchio = not args.skip_pinocchio
    if pinocchio:
        import pinocchio as pin

        from gen.bench_models import pinocchio_model

        model, source = pinocchio_model(robot)
        free = pin.Model(model)
        free.gravity.linear = np.zeros(3)
        namespace.update(pin=pin, model=model, data=model.createData(), free=free, free_data=free.createData(),
                         pinocchio_states=list(zip(states["q"], states["qd"], states["qdd"])),
                         parameters=np.array(robot.standard_parameters()),
                         pinocchio_parameters=np.concatenate([inertia.toDynamicParameters()
                                                              for inertia in model.inertias[1:]]))
        print(f"{name}: Pinocchio model from {source}", flush=True)
    check_agreement(name, dynamics, casadi, namespace if pinocchio else None, states)
    rows = []
    for quantity in QUANTITIES:
        arguments = ", ".join(INPUTS[quantity])
        batch = ", ".join(key.upper() for key in INPUTS[quantity])
        namespace.update(casadi_function=casadi[quantity],
                         out=getattr(dynamics, quantity)(*(single[key] for key in INPUTS[quantity])))
        single_statements = {
            "ours": f"dynamics.{quantity}({arguments})",
            "out": f"dynamics.{quantity}({arguments}, out=out)",
            "unchecked": f"unchecked.{quantity}({arguments})",
            "casadi": f"casadi_function({arguments})",
        }
        batch_statements = {
            "batched": f"dynamics.{quantity}({batch})",
            "batched2": f"dynamics.{quantity}({batch}, threads=2)",
            "batched_unchecked": f"unchecked.{quantity}({batch})",
        }
        if pinocchio:
            single_statements["pinocchio"] = PINOCCHIO_CALLS[quantity]
            batch_statements["pinocchio_loop"] = f"for q, qd, qdd in pinocchio_chunk: {PINOCCHIO_CALLS[quantity]}"
        best = {side: float("inf") for side in single_statements}
        chunks = range(0, args.python_states, CHUNK)
        best_chunk = {side: [float("inf")] * len(chunks) for side in batch_statements}
        for repeat in range(args.python_repeats):  # interleaved: load on the machine hits every side alike
            for side, statement in single_statements.items():
                calls = _casadi_calls(args) if side == "casadi" else args.python_calls
                best[side] = min(best[side], _seconds(statement, namespace, calls))
            for k, start in enumerate(chunks):
                stop = start + CHUNK
                namespace.update(pinocchio_chunk=namespace.get("pinocchio_states", [])[start:stop],
                                 **{key.upper(): value[start:stop] for key, value in states.items()})
                for side in _rotated(list(batch_statements), repeat):  # the first side finds the piece out of cache
                    best_chunk[side][k] = min(best_chunk[side][k], _seconds(batch_statements[side], namespace, 1))
        best.update({side: sum(times) / args.python_states for side, times in best_chunk.items()})
        rows.append({"robot": name, "quantity": quantity, **{side: 1e9 * value for side, value in best.items()}})
    return rows


def _rotated(sides: list[str], repeat: int) -> list[str]:
    """The sides in turn order for this repeat: each goes first in some repeats."""
    shift = repeat % len(sides)
    return sides[shift:] + sides[:shift]


def _casadi_calls(args: argparse.Namespace) -> int:
    return max(1, args.python_calls // 100)  # ~35 us per call


def check_agreement(name: str, dynamics, casadi: dict, namespace: dict | None, states: dict[str, np.ndarray]) -> None:
    """Ours (batched) against the timed Pinocchio statements (namespace; None: no Pinocchio) on
    every state and against CasADi on the first CASADI_CHECKED; refuse to time if they differ by
    more than AGREEMENT."""
    differences = {}
    for quantity in QUANTITIES:
        inputs = [states[key] for key in INPUTS[quantity]]
        ours = getattr(dynamics, quantity)(*inputs)
        symbolic = np.array([np.array(casadi[quantity](*(x[k] for x in inputs))).reshape(ours.shape[1:])
                             for k in range(CASADI_CHECKED)])
        differences[quantity] = relative_difference(ours[:CASADI_CHECKED], symbolic)
        if namespace is not None:
            statement = compile(PINOCCHIO_CALLS[quantity], "<pinocchio>", "eval")
            pinocchio = np.array([np.array(eval(statement, namespace, {"q": q, "qd": qd, "qdd": qdd}))
                                  for q, qd, qdd in namespace["pinocchio_states"]]).reshape(ours.shape)  # 1 x 10N too
            if quantity == "regressor":  # parameters of different frames on the two sides: Y pi = tau on both
                ours, pinocchio = ours @ namespace["parameters"], pinocchio @ namespace["pinocchio_parameters"]
            differences[quantity] = max(differences[quantity], relative_difference(ours, pinocchio))
    print(f"{name}: max relative difference of ours to {'Pinocchio and ' if namespace else ''}CasADi: "
          + ", ".join(f"{q} {d:.1e}" for q, d in differences.items()), flush=True)
    failing = {q: d for q, d in differences.items() if not d <= AGREEMENT}
    if failing:
        raise RuntimeError(f"{name}: ours and the references differ by {failing} (> {AGREEMENT}); not timing")


def run_python_table(args: argparse.Namespace) -> None:
    """Print the from-Python table."""
    build_dir = Path(args.build_dir) / "python" if args.build_dir else None  # None: the per-user cache
    rows = []
    with tempfile.TemporaryDirectory(prefix="gen-bench-python-") as scratch:
        for name in args.python_robots:
            folder = emit(build_model(load(name)), Path(scratch))
            rows.extend(time_robot(name, folder, build_dir, args))
    print_table(rows, args)


def print_table(rows: list[dict], args: argparse.Namespace) -> None:
    """The table: single-call ns, ratio to Pinocchio, batched ns/state and speed-up."""
    nan = float("nan")
    print(f"\nfrom Python (ns per call, one process; single: best of {args.python_repeats} x {args.python_calls} calls "
          f"on one random state, CasADi {_casadi_calls(args)} calls; batched and Pin.loop: {args.python_states} "
          f"states in calls on {CHUNK}, ns per state, sum of each call's best of {args.python_repeats})")
    print(f"{'robot':7} {'function':17} {'ours':>6} {'out=':>6} {'check':>5} {'Pin.':>6} {'ratio':>5} {'CasADi':>7}   "
          f"{'batched':>7} {'2 thr.':>6} {'check':>5} {'Pin.loop':>8} {'Mstates/s':>9} {'x Pin.':>6}")
    for row in rows:
        pin, loop = row.get("pinocchio", nan), row.get("pinocchio_loop", nan)
        ratio, speedup, rate = row["ours"] / pin, loop / row["batched"], 1e3 / row["batched"]
        flags = [f"ratio > {SINGLE_TARGET}"] if ratio > SINGLE_TARGET else []
        robot, quantity, target_rate, target_speedup = BATCHED_TARGET
        if (row["robot"], row["quantity"]) == (robot, quantity):
            flags += [f"< {target_rate:.0f} Mstates/s"] if rate < target_rate else []
            flags += [f"x Pin. < {target_speedup:.0f}"] if speedup < target_speedup else []
        print(f"{row['robot']:7} {row['quantity']:17} {row['ours']:6.0f} {row['out']:6.0f} "
              f"{row['ours'] - row['unchecked']:5.0f} {pin:6.0f} {ratio:5.2f} {row['casadi']:7.0f}   "
              f"{row['batched']:7.1f} {row['batched2']:6.1f} {row['batched'] - row['batched_unchecked']:5.1f} "
              f"{loop:8.0f} {rate:9.2f} {speedup:6.1f}" + (f"  ({'; '.join(flags)})" if flags else ""))
    robot, quantity, target_rate, target_speedup = BATCHED_TARGET
    print(f"ratio = ours / Pin. (target <= {SINGLE_TARGET}); check = ours - ours built without the finiteness "
          f"check; x Pin. = Pin.loop / batched; targets for {robot} {quantity} batched: >= {target_rate:.0f} "
          f"Mstates/s, x Pin. >= {target_speedup:.0f}")
