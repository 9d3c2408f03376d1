"""`python -m wamrc COMMAND ...`: the thesis' experiments and the gain design.

Each command lives in its own module, which provides `configure(parser)` and `main(args)`;
modules are imported only when their command runs, so `design` does not load MuJoCo. A cache
directory that cannot be written (gen.cache) or a bad option ends any command with one line and
status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import NoReturn

from gen.cache import CacheError
from gen.files import one_line
from wamrc.cli import input_error

COMMANDS = {
    "design": ("wamrc.design.cli", "LMI gain design of the repetitive controller, with its checks"),
    "case1": ("wamrc.experiments.case1", "Case 1: the perfectly linearised joint (Table 1, Figs. 6, 9-11)"),
    "case2": ("wamrc.experiments.case2", "Case 2: one WAM rollout in MuJoCo"),
    "tables": ("wamrc.experiments.tables", "Case 2: regenerate Tables 2-5 and Figs. 14-34"),
    "run": ("wamrc.experiments.run_file", "run one experiment file (robot, task, controller, imperfections)"),
    "sweep": ("wamrc.experiments.sweep", "Monte Carlo over sampled imperfections, on Dask"),
    "robustness": ("wamrc.experiments.robustness", "CT vs RC (thesis and LMI gains) under each imperfection"),
    "render": ("wamrc.experiments.render", "render a WAM rollout offscreen to images or a video"),
    "excite": ("wamrc.identification.excitation", "optimal Fourier excitation trajectory for identification"),
    "collect": ("wamrc.identification.collect", "identification data: track an excitation in MuJoCo, write the CSV log"),
    "identify": ("wamrc.identification.identify", "estimate a robot's dynamic parameters from a measurement log"),
    "identification-study": ("wamrc.identification.study", "excite, collect, identify the simulated WAM; close the "
                                                            "CT loop on the identified model"),
}


class OneLineParser(argparse.ArgumentParser):
    """argparse with its errors on one line (`PROG: error: MESSAGE (PROG -h: usage)`), exit 2."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {one_line(message)} ({self.prog} -h: usage)", file=sys.stderr)
        sys.exit(2)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m wamrc", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for name, (module_name, help_text) in COMMANDS.items():
        sub = commands.add_parser(name, help=help_text, add_help=False)  # the module parses -h
        sub.set_defaults(module_name=module_name)
    arguments, rest = parser.parse_known_args(argv)
    module = importlib.import_module(arguments.module_name)
    sub_parser = OneLineParser(prog=f"python -m wamrc {arguments.command}", description=COMMANDS[arguments.command][1])
    module.configure(sub_parser)
    try:
        return int(module.main(sub_parser.parse_args(rest)) or 0)
    except CacheError as error:
        raise input_error(arguments.command, str(error)) from None


if __name__ == "__main__":
    sys.exit(main())
