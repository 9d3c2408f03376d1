"""A small mutator of C (and of the C in the Jinja templates of the emitted C): it lists every
operator, comparison, logical connective and numeric constant outside comments, strings,
preprocessor lines and template tags, and makes one mutant per site:

- arithmetic  + <-> -,  * <-> /;  comparison  < <-> <=,  > <-> >=,  == <-> !=;
- logical  && <-> ||;  a numeric constant c -> c + 1 (integers) or 2 c (reals; 0 -> 1).

A mutant is the file with that one change; mutation.__main__ writes it into a scratch copy of
the repository and runs the module's tests there (a failing test kills it)."""

from __future__ import annotations

import re
from dataclasses import dataclass

SWAPS = {"+": "-", "-": "+", "*": "/", "/": "*", "<": "<=", "<=": "<", ">": ">=", ">=": ">", "==": "!=",
         "!=": "==", "&&": "||", "||": "&&"}
_SKIP = re.compile(r"""
    /\*.*?\*/ | //[^\n]* | "(?:\\.|[^"\\])*" | '(?:\\.|[^'\\])*'   # comments, strings, characters
    | \{\{.*?\}\} | \{%.*?%\} | \{\#.*?\#\}                             # template tags
    | ^[ \t]*\#[^\n]*(?:\\\n[^\n]*)*                                    # preprocessor lines
    """, re.S | re.M | re.X)
_TOKEN = re.compile(r"""
    (?P<number>(?<![\w.])(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?[fFuUlL]*(?![\w.]))
    | (?P<operator>&&|\|\||<=|>=|==|!=|->|\+\+|--|\+=|-=|\*=|/=|<<|>>|[-+*/<>])
    | (?P<word>[A-Za-z_]\w*)
    | (?P<other>[^\s\w])
    """, re.X)


@dataclass(frozen=True)
class CMutant:
    """One change at `offset` of the file: `original` -> `replacement`, on `line`."""

    path: str
    offset: int
    line: int
    original: str
    replacement: str

    @property
    def name(self) -> str:
        return f"{self.path}:{self.line}:{self.offset}:{self.original}->{self.replacement}"

    def apply(self, text: str) -> str:
        assert text[self.offset:self.offset + len(self.original)] == self.original, self.name
        return text[:self.offset] + self.replacement + text[self.offset + len(self.original):]


def _mutated_number(text: str) -> str | None:
    match = re.fullmatch(r"([\d.]+(?:[eE][+-]?\d+)?)([fFuUlL]*)", text)
    if match is None:
        return None
    digits, suffix = match.groups()
    if re.fullmatch(r"\d+", digits):
        return f"{int(digits) + 1}{suffix}"
    value = float(digits)
    return f"{(2.0 * value if value else 1.0)!r}{suffix}"


def mutants(path: str, text: str) -> list[CMutant]:
    """Every mutant of the C text of `path` (module docstring)."""
    spans = [(m.start(), m.end()) for m in _SKIP.finditer(text)]
    result = []
    position, previous = 0, None
    for start, end in spans + [(len(text), len(text))]:
        for token in _TOKEN.finditer(text, position, start):
            kind, value, offset = token.lastgroup, token.group(), token.start()
            line = text.count("\n", 0, offset) + 1
            if kind == "number":
                replacement = _mutated_number(value)
                if replacement is not None:
                    result.append(CMutant(path, offset, line, value, replacement))
            elif kind == "operator" and value in SWAPS:
                # a unary sign or a pointer's * after an operator, '(' , ',' or '=' is not arithmetic
                binary = previous is not None and (previous[0] in ("number", "word") or previous[1] in (")", "]"))
                if value in ("*", "-", "+") and not binary:
                    pass
                elif value == "*" and previous is not None and previous[1] in TYPE_WORDS:
                    pass
                else:
                    result.append(CMutant(path, offset, line, value, SWAPS[value]))
            previous = (kind, value)
        position = end
        previous = None
    return result


TYPE_WORDS = {"void", "char", "int", "float", "double", "real", "const", "unsigned", "size_t", "mjModel", "mjData",
              "mjtNum", "mjfTime"}
"""Words after which * declares a pointer (`double *q`), not a product."""
