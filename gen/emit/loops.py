"""The C loops of the base-frame forms (gen.base_frame): M, C and Y of a large chain as dot
products of the factor arrays that the translated factor Function writes into local arrays.

Each entry is one dot product of two 6-vectors, summed in a fixed order, so the result does not
depend on whether the compiler vectorises the loop (the loops run over contiguous entries of
the factors, stored row-major: component c of joint k at [c * N + k]).
"""

from __future__ import annotations


def dot(motion: str, motion_index: str, force: str, force_index: str, stride: int) -> str:
    """The C expression motion_k . force_j: sum over the 6 components c of
    motion[c * stride + k] * force[c * stride + j], in order."""
    terms = [f"{motion}[{_offset(c, stride, motion_index)}] * {force}[{_offset(c, stride, force_index)}]"
             for c in range(6)]
    return " + ".join(terms)


def _offset(component: int, stride: int, index: str) -> str:
    return index if component == 0 else f"{component * stride} + {index}"


def mass_matrix(n: int, output: str, rotor: bool) -> list[str]:
    """M_jk = S_k . F_j (k <= j) row by row (contiguous in k), then D_j on the diagonal if `rotor`,
    then the upper triangle mirrored."""
    lines = [f"for (int j = 0; j < {n}; ++j) {{",
             f"    for (int k = 0; k <= j; ++k) {output}[j * {n} + k] = {dot('S', 'k', 'F', 'j', n)};"]
    if rotor:
        lines.append(f"    {output}[j * {n} + j] = {output}[j * {n} + j] + D[j];")
    return lines + ["}", *mirror(n, output)]


def mirror(n: int, output: str) -> list[str]:
    """The upper triangle of an n x n row-major matrix set to its lower one."""
    return [f"for (int j = 0; j < {n}; ++j) {{",
            f"    for (int k = 0; k < j; ++k) {output}[k * {n} + j] = {output}[j * {n} + k];",
            "}"]


def coriolis_matrix(n: int, output: str, real: str) -> list[str]:
    """C_jk = 2 Sdot_k . F_j + (S_k . Q_j - S_k . G_j) (k < j) row by row, each C_kj = S_k . Q_j +
    S_k . G_j kept in `upper` and stored once the row is done; the diagonal C_jj = S_j . Q_j + S_j . G_j."""
    return [f"for (int j = 0; j < {n}; ++j) {{",
            f"    {real} upper[{n}];",
            "    for (int k = 0; k < j; ++k) {",
            f"        const {real} along_q = {dot('S', 'k', 'Q', 'j', n)};",
            f"        const {real} along_g = {dot('S', 'k', 'G', 'j', n)};",
            f"        const {real} doubled = {dot('Sdot', 'k', 'F', 'j', n)};",
            "        upper[k] = along_q + along_g;",
            f"        {output}[j * {n} + k] = (doubled + doubled) + (along_q - along_g);",
            "    }",
            f"    for (int k = 0; k < j; ++k) {output}[k * {n} + j] = upper[k];",
            f"    {output}[j * {n} + j] = ({dot('S', 'j', 'Q', 'j', n)}) + ({dot('S', 'j', 'G', 'j', n)});",
            "}"]


def regressor(n: int, output: str, drive_columns: int, zero: str) -> list[str]:
    """Y_j,(i,c) = S_j . W_ic for j <= i, 0 for j > i; then the drive columns Yd."""
    width, links = 10 * n + drive_columns, 10 * n
    terms = " + ".join(f"S[{_offset(c, n, 'j')}] * W[{_offset(c, links, 'column')}]" for c in range(6))
    lines = [f"for (int j = 0; j < {n}; ++j) {{",
             f"    for (int column = 0; column < 10 * j; ++column) {output}[j * {width} + column] = {zero};",
             f"    for (int column = 10 * j; column < {links}; ++column) {output}[j * {width} + column] = {terms};"]
    if drive_columns:
        lines.append(f"    for (int column = 0; column < {drive_columns}; ++column) "
                     f"{output}[j * {width} + {links} + column] = Yd[j * {drive_columns} + column];")
    return lines + ["}"]
