"""mutation/REPORT.md from mutation/results/*.json and mutation/equivalent.toml."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
EQUIVALENT = HERE / "equivalent.toml"
REPORT = HERE / "REPORT.md"


def equivalent_arguments() -> dict[str, str]:
    """mutant name -> why it computes what the original computes (mutation/equivalent.toml)."""
    if not EQUIVALENT.exists():
        return {}
    return {name: entry["why"] for name, entry in tomllib.loads(EQUIVALENT.read_text()).items()}


def write_report() -> Path:
    arguments = equivalent_arguments()
    lines = ["# Mutation report", "",
             "Written by `python -m mutation MODULE` (mutation/__main__.py) from mutation/results/; the argument for",
             "each equivalent mutant is in mutation/equivalent.toml. Score = killed / (mutants - equivalent).", "",
             "| module | mutants | killed | equivalent | survived | score | run [s] |", "|---|---|---|---|---|---|---|"]
    sections = []
    for path in sorted(RESULTS.glob("*.json")):
        record = json.loads(path.read_text())
        mutants = record["mutants"]
        killed = [m for m in mutants if m["status"] == "killed"]
        equivalent = [m for m in mutants if m["status"] != "killed" and m["name"] in arguments]
        survived = [m for m in mutants if m["status"] != "killed" and m["name"] not in arguments]
        counted = len(mutants) - len(equivalent)
        score = f"{100.0 * len(killed) / counted:.1f} %" if counted else "-"
        smoke = " (smoke run)" if record.get("smoke") else ""
        lines.append(f"| {record['module']}{smoke} | {len(mutants)} | {len(killed)} | {len(equivalent)} | "
                     f"{len(survived)} | {score} | {record['seconds']} |")
        section = [f"## {record['module']}{smoke}", "",
                   f"Files: {', '.join(record['python_files'] + record['c_files'])}. "
                   f"Tests: {' '.join(record['tests'])}.", ""]
        if survived:
            section += ["Surviving (not killed, not argued equivalent):", ""]
            section += [f"- `{m['name']}` ({m['status']})\n\n```diff\n{m['diff']}\n```" for m in survived]
            section.append("")
        if equivalent:
            section += ["Equivalent:", ""]
            section += [f"- `{m['name']}`: {arguments[m['name']]}\n\n```diff\n{m['diff']}\n```" for m in equivalent]
            section.append("")
        sections.append("\n".join(section))
    REPORT.write_text("\n".join(lines) + "\n\n" + "\n".join(sections))
    return REPORT
