"""Text-level damage of a file for the property-based tests (test_fuzz_robot_files.py,
test_fuzz_runtime_files.py): most often none, else one line duplicated, deleted or cut, a
byte-order mark, or stray bytes."""

from __future__ import annotations

from hypothesis import strategies as st


@st.composite
def damaged(draw, text: bytes) -> bytes:
    """`text`, as is (15 times in 20) or damaged once (module docstring)."""
    damage = draw(st.sampled_from(["none"] * 15 + ["duplicate line", "delete line", "truncate", "bom", "bytes"]))
    lines = text.splitlines(keepends=True)
    k = draw(st.integers(0, max(len(lines) - 1, 0)))
    if damage == "duplicate line" and lines:
        lines.insert(k, lines[k])
    elif damage == "delete line" and lines:
        lines.pop(k)
    elif damage == "truncate":
        return text[:draw(st.integers(0, len(text)))]
    elif damage == "bom":
        return b"\xef\xbb\xbf" + text
    elif damage == "bytes":
        lines.insert(k, draw(st.binary(min_size=1, max_size=8)))
    return b"".join(lines)
