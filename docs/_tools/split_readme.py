"""One-off migration: copies README.md's sections into the docs pages (run once, then the pages
are edited by hand; kept for the record of where each page's text came from)."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LINES = (ROOT / "README.md").read_text().splitlines()


def find(text, start=0):
    for i in range(start, len(LINES)):
        if LINES[i].startswith(text):
            return i
    raise SystemExit(f"not found: {text}")


# page: (title, [(first line text, end line text or None)])
PAGES = {
    "getting-started": ("Getting started", [("## Install", "## The generator")]),
    "bring-your-own-robot": ("Bring your own robot: URDF and MJCF", [("### Bring your own robot", "### Generating code")]),
    "generator/index": ("The generator: `python -m gen`", [("### Generating code", "### Robot files")]),
    "generator/robot-files": ("Robot files and validation", [("### Robot files", "### The C API")]),
    "generator/c-api": ("The C API", [("### The C API", "### The CasADi functions")]),
    "generator/casadi": ("The CasADi functions", [("### The CasADi functions", "### Model terms")]),
    "generator/model-terms": ("Model terms: drives, Coriolis matrix, regressor, base parameters", [("### Model terms", "### The Python API")]),
    "generator/python-api": ("The Python API", [("### The Python API", "### How the model is derived")]),
    "generator/derivation": ("How the model is derived", [("### How the model is derived", "## Firmware")]),
    "firmware": ("Firmware: the controller in C", [("## Firmware", "## Performance")]),
    "performance": ("Performance", [("## Performance", "## The runtime")]),
    "runtime": ("The runtime: `wamrc`", [("## The runtime", "## Experiments")]),
    "gain-design": (None, [("### Gain design", "### Case 1")]),
    "case1": (None, [("### Case 1", "**Baselines in the loop as built**")]),
    "case2": ("Case 2: the WAM in MuJoCo", [("### Case 2", "**What those conclusions rest on**")]),
    "conclusions": ("The project's own conclusions", []),
    "experiments": (None, [("### Your robot, your task", "### Robustness")]),
    "robustness": (None, [("### Robustness", "### Monte Carlo")]),
    "monte-carlo": (None, [("### Monte Carlo", "## Identification")]),
    "identification": ("Identification: the arm you actually have", [("## Identification", "## Tests")]),
    "testing": ("Tests", [("## Tests", "### Mutation testing")]),
    "mutation": ("Mutation testing", [("### Mutation testing", None)]),
}


def section(start, end):
    first = find(start)
    last = find(end, first + 1) if end else len(LINES)
    return LINES[first:last]


def relevel(lines, title):
    """The section's own heading becomes the page's H1 (title); the rest shift up to match."""
    if title is None:
        title = lines[0].lstrip("#").strip()
    out, fence = [f"# {title}", ""], False
    base = None
    for line in lines[1:] if lines and lines[0].startswith("#") else lines:
        if line.startswith("```"):
            fence = not fence
        match = re.match(r"(#+) (.*)", line)
        if match and not fence:
            level = len(match.group(1))
            base = base or level
            line = "#" * max(2, level - base + 2) + " " + match.group(2)
        out.append(line)
    return out


for page, (title, parts) in PAGES.items():
    lines = []
    for start, end in parts:
        lines += section(start, end)
    path = ROOT / "docs" / f"{page}.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(relevel(lines, title)).rstrip() + "\n")

# The conclusions page: Case 1's baselines and Case 2's "what those conclusions rest on".
case1 = section("**Baselines in the loop as built**", "### Case 2")
case2 = section("**What those conclusions rest on**", "### Your robot, your task")
text = ["# The project's own conclusions", "",
        "The reproduction of the thesis is in [Case 1](case1.md) and [Case 2](case2.md); this page",
        "holds what the project itself concludes, from its baselines in the loop as built.", "",
        "## Case 1: baselines in the loop as built", "", *case1, "",
        "## Case 2: what those conclusions rest on", "", *case2]
(ROOT / "docs" / "conclusions.md").write_text("\n".join(text).rstrip() + "\n")
