"""The mutation targets: per module, the files mutated and the fast tests that must catch a
wrong answer in them. Python files are mutated by mutmut, C files and the C templates by
mutation.c_mutator. Test node ids are pytest's, run from the repository root."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Target:
    """One module of the report: `python_files` (mutmut), `c_files` (our C mutator), `tests`
    (pytest arguments), and `timeout` [s] of one mutant's test run (the C mutator's)."""

    python_files: tuple[str, ...] = ()
    c_files: tuple[str, ...] = ()
    tests: tuple[str, ...] = ()
    timeout: float = 600.0


TARGETS: dict[str, Target] = {
    "identification": Target(
        python_files=("wamrc/identification/least_squares.py", "wamrc/identification/consistent.py",
                      "wamrc/identification/filtering.py"),
        tests=("tests/test_identification.py",
               "tests/test_estimation.py::test_noise_free_collected_data_give_the_true_torque",
               "tests/test_estimation.py::test_the_semidefinite_constraint_is_what_makes_the_estimate_consistent",
               "tests/test_estimation.py::test_the_standard_deviations_cover_the_truth")),
    "control": Target(
        python_files=("wamrc/control/computed_torque.py", "wamrc/control/repetitive.py", "wamrc/control/gains.py"),
        tests=("tests/test_controllers.py",)),
    "design": Target(
        python_files=("wamrc/design/lmi.py", "wamrc/design/stability.py"),
        tests=("tests/test_design.py", "tests/test_stability.py")),
    "plant": Target(
        python_files=("wamrc/plant/simulator.py", "wamrc/plant/friction.py", "wamrc/plant/closed_loop.py"),
        c_files=("wamrc/plant/plant_step.c", "wamrc/plant/closed_loop.c", "wamrc/plant/friction_passive.c"),
        tests=("tests/test_plant_step.py", "tests/test_friction.py", "tests/test_plant.py", "tests/test_runner.py",
               # the two slowest runner tests (an LMI design, the run command's files: 90 s of a 4 min run) step
               # the plant as the others do
               "-k", "not (certified_in_the_loops_as_built or run_command_writes)")),
    # being rewritten by other engineers while this tool was written: commands exist, runs to come
    "gen_recursive": Target(python_files=("gen/recursive.py",),
                            tests=("tests/test_recursive_equals_trace.py", "tests/test_closed_forms.py")),
    "gen_derivations": Target(
        python_files=("gen/geometry.py", "gen/kinematics.py", "gen/trace.py", "gen/drives.py", "gen/base_parameters.py"),
        tests=("tests/test_geometry.py", "tests/test_closed_forms.py", "tests/test_model_terms.py")),
    "gen_emitters": Target(python_files=("gen/emit/c_code.py", "gen/emit/controller.py", "gen/emit/split.py"),
                           tests=("tests/test_emit.py", "tests/test_emit_split.py")),
    "firmware_c": Target(c_files=("templates/controller.c.j2",),
                         tests=("tests/test_controller_c.py::test_c_tests_pass",
                                "tests/test_controller_c.py::test_run_time_parameter_controller_equals_the_reference_on_random_signals",
                                "tests/test_controller_c.py::test_bad_configuration_is_an_error_code_with_a_message",
                                "tests/test_controller_c.py::test_replay_of_5_s_of_case_2_is_bit_identical"),
                         timeout=300.0),
    "experiments": Target(python_files=("wamrc/experiments/runner.py", "wamrc/experiments/metrics.py",
                                        "wamrc/experiments/imperfections.py"),
                          tests=("tests/test_runner.py", "tests/test_sweep.py")),
}
