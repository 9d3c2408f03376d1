"""Mutation testing of the core modules (developer tooling, not part of the wheel).

`python -m mutation MODULE` runs one module's mutants against its fast, relevant tests and
writes mutation/results/MODULE.json and the report mutation/REPORT.md. See mutation/targets.py
for the modules and README.md ("Mutation testing") for how to read and extend the report.
"""
