"""Distribute the emitted C functions over translation units (.c files) of bounded size.

gcc holds a whole translation unit in memory, so even with every C function bounded
(gen.emit.split) its memory, and its time, grow with the size of the unit: the 96-DOF folder in
one unit, 47 MB of C, took gcc -O2 169 s and 2.1 GB. So the dynamics are emitted as

- NAME_dynamics.c: the dynamics core (CORE: M, V, G, tau and, with the drives, friction),
- NAME_<quantity>.c: each further model term (coriolis_matrix, regressor, base_regressor, whose
  outputs have O(N^2) entries) in a unit of its own,
- NAME_forward_dynamics.c, NAME_derivatives.c, NAME_kinematics.c: the forward dynamics and
  M^-1, the derivatives of the dynamics, the frame kinematics (GROUPS),

and a unit that would exceed max_statements statements continues in NAME_<base>_2.c,
NAME_<base>_3.c, ...: whole parts of its functions (gen.emit.split) are filled into a unit in
order while it stays within the limit. A part called from another unit (the one holding its
public function, which comes right after its last part) is external instead of static, with
its prototype in both units; the parts and the calls are the same, so no operation is added and
the results are bit-identical. Every function is declared in the one header NAME_dynamics.h:
compile every .c of the folder (the manifest's `sources` lists them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

from gen.model import DERIVATIVES, KINEMATICS, QUANTITIES

if TYPE_CHECKING:  # gen.emit.c_code renders the units
    from gen.emit.c_code import CFunction, CPart

CORE = (*QUANTITIES, "friction")
"""The quantities of NAME_dynamics.c; every other one has a unit of its own, or of its GROUPS."""
GROUPS = {"forward_dynamics": "forward_dynamics", "mass_matrix_inverse": "forward_dynamics",
          **dict.fromkeys(DERIVATIVES, "derivatives"), **dict.fromkeys(KINEMATICS, "kinematics")}
"""The units outside the core that hold several quantities: NAME_forward_dynamics.c (qdd, M^-1),
NAME_derivatives.c (both derivatives), NAME_kinematics.c (every frame function)."""
MAX_UNIT_STATEMENTS = 200_000
"""Statements per translation unit: about the 96-DOF core's 150,000 (10.6 s and 322 MB of gcc
-O2); the 96-DOF units of 200,000 took at most 57 s of CPU and 331 MB (README, Large robots)."""
CORE_BASE = "dynamics"


@dataclass(frozen=True)
class Piece:
    """What a unit holds of one function: some of its parts (in order) and, after them if
    `public`, the public function itself (a function of one part: that part, inline)."""

    quantity: str
    function: CFunction
    parts: tuple[CPart, ...]
    public: bool


@dataclass(frozen=True)
class Unit:
    """One .c file: its name, what it defines in order, the parts of other units its public
    functions call (`imports`) and the names of its parts that other units call (`exports`)."""

    file: str
    pieces: tuple[Piece, ...]
    imports: tuple[CPart, ...] = ()
    exports: frozenset[str] = frozenset()

    @property
    def quantities(self) -> list[str]:
        """The quantities whose code (public function or parts) this unit holds, in order."""
        return list(dict.fromkeys(piece.quantity for piece in self.pieces))

    @property
    def has_parts(self) -> bool:
        """True if the unit defines a part (and so needs the NOINLINE macro)."""
        return any(len(piece.function.parts) > 1 for piece in self.pieces)

    @property
    def has_trig(self) -> bool:
        """True if a function of the unit has a trig prologue (and so needs NAME_sincos)."""
        return any(piece.public and piece.function.prologue for piece in self.pieces)

    @property
    def external(self) -> tuple[CPart, ...]:
        """The parts shared with other units: those this unit calls but does not define, then
        those it defines for other units (each declared before its use or definition)."""
        return self.imports + tuple(part for piece in self.pieces for part in piece.parts if part.name in self.exports)

    @property
    def statements(self) -> int:
        """The statements of the parts it defines."""
        return sum(len(part.statements) for piece in self.pieces for part in piece.parts)


def group_of(quantity: str) -> str:
    """The base name of the units holding `quantity`: "dynamics" for the core, its GROUPS entry,
    else itself."""
    return CORE_BASE if quantity in CORE else GROUPS.get(quantity, quantity)


def units(prefix: str, functions: dict[str, CFunction], max_statements: int | None = MAX_UNIT_STATEMENTS) -> list[Unit]:
    """The translation units of the C functions `functions` (quantity -> CFunction, in emission
    order), each of at most max_statements statements unless a single part is longer (None:
    one unit per group, however long)."""
    groups: dict[str, list[tuple[str, CFunction]]] = {}
    for quantity, function in functions.items():
        groups.setdefault(group_of(quantity), []).append((quantity, function))
    placed: list[tuple[str, list[Piece]]] = []
    for base, members in groups.items():
        filled: list[list[Piece]] = [[]]
        size = 0
        for quantity, function in members:
            chunk: list[CPart] = []
            for part in function.parts:
                if max_statements is not None and size and size + len(part.statements) > max_statements:
                    if chunk:
                        filled[-1].append(Piece(quantity, function, tuple(chunk), False))
                    filled.append([])
                    chunk, size = [], 0
                chunk.append(part)
                size += len(part.statements)
            filled[-1].append(Piece(quantity, function, tuple(chunk), True))
        placed += [(f"{prefix}_{base}{'' if index == 0 else f'_{index + 1}'}.c", pieces)
                   for index, pieces in enumerate(filled)]
    home = {part.name: file for file, pieces in placed for piece in pieces for part in piece.parts}
    called_from = {part.name: file for file, pieces in placed for piece in pieces if piece.public
                   for part in piece.function.parts}
    return [Unit(file, tuple(pieces),
                 tuple(part for piece in pieces if piece.public for part in piece.function.parts
                       if home[part.name] != file),
                 frozenset(name for name, defined in home.items() if defined == file and called_from[name] != file))
            for file, pieces in placed]


def source_files(prefix: str, quantities: Sequence[str]) -> list[str]:
    """The .c files of `quantities` when no unit continues in a second file (every shipped
    robot): NAME_dynamics.c, then NAME_<quantity>.c per quantity outside the core."""
    return [f"{prefix}_{base}.c" for base in dict.fromkeys(group_of(quantity) for quantity in quantities)]
