"""Write examples/realtime/gains.h: the RC gains of the real-time example for each loop rate.

    python examples/realtime/design_gains.py [--rates 1000 500] [--out examples/realtime/gains.h]

For every rate, the as-built design of wamrc.design (`python -m wamrc design --method as-built`,
DesignSpec.as_built) for the loop this example builds at that rate: Ts = 1 / rate, one sample of
latency (the simulated device applies a torque one period after it is written, like the WAM's CAN
bus) and the backward-difference velocity (realtime.c differentiates the encoder positions), the
thesis' wc = 20 pi rad/s and L from eq. 139 for a 1 s reference period. The gains are written to
7 significant digits, the digits the design proves independent of rounding (README, gain design).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from wamrc.design.lmi import DesignSpec, design_gains
from wamrc.design.stability import Implementation, LoopSpec

HERE = Path(__file__).resolve().parent
RATES = (1000.0, 500.0)
PERIOD = 1.0
"""The example's reference period L_Ref [s]."""


def loop_as_built(rate: float) -> tuple[LoopSpec, Implementation]:
    """The example's loop at `rate` [Hz]: the thesis' wc and L, one sample of latency, differenced velocity."""
    sample_time = 1.0 / rate
    return LoopSpec.from_period(PERIOD, sample_time=sample_time), Implementation(latency=1, velocity="difference",
                                                                                 sample_time=sample_time)


def designed(rate: float) -> tuple[float, float, float, float]:
    """(KP, KD, Krc, L) of the as-built design for the example's loop at `rate`, rounded to 7 digits."""
    loop, implementation = loop_as_built(rate)
    gains = design_gains(DesignSpec.as_built(loop=loop, implementations=(implementation,))).gains
    return tuple(float(f"{value:.6e}") for value in (gains.kp, gains.kd, gains.krc, loop.delay))


def header_text(rates: tuple[float, ...] = RATES) -> str:
    """The text of gains.h for `rates`."""
    rows = []
    for rate in rates:
        kp, kd, krc, delay = designed(rate)
        rows.append(f"    {{{rate:.1f}, {kp:.6e}, {kd:.6e}, {krc:.6e}, {delay:.6e}}},")
    return "\n".join([
        "/* gains.h -- written by `python examples/realtime/design_gains.py`; do not edit.",
        " * The RC gains (KP, KD, Krc) and delay L [s] of examples/realtime/realtime.c for each loop rate:",
        " * the as-built design (wamrc.design, DesignSpec.as_built) for that rate's loop as this example",
        " * builds it: one sample of latency, backward-difference velocity, wc = 20 pi rad/s, L for a 1 s",
        " * reference period (eq. 139). */",
        "#ifndef REALTIME_GAINS_H",
        "#define REALTIME_GAINS_H",
        "",
        "typedef struct {",
        "    double rate, kp, kd, krc, delay;",
        "} realtime_gains;",
        "",
        "static const realtime_gains REALTIME_GAINS[] = {",
        *rows,
        "};",
        "",
        "#endif /* REALTIME_GAINS_H */",
        "",
    ])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python examples/realtime/design_gains.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--rates", type=float, nargs="+", default=list(RATES), help="loop rates [Hz]")
    parser.add_argument("--out", type=Path, default=HERE / "gains.h", help="output header (default %(default)s)")
    args = parser.parse_args(argv)
    text = header_text(tuple(args.rates))
    temporary = args.out.with_name(args.out.name + ".tmp")
    temporary.write_text(text)
    temporary.replace(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
