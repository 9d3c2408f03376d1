"""The docs' own Sphinx extension: the ``results-table`` directive.

    ```{results-table} results/operations.json
    ```

renders a results file (the format of :mod:`wamrc.results`, path relative to docs/) as a table
with its title as caption and, below it, the line naming the command, date, commit, machine and
generator that produced it. A file of another schema is a build error.
"""

from __future__ import annotations

from pathlib import Path

from docutils import nodes
from sphinx.util.docutils import SphinxDirective

from wamrc import results


class ResultsTable(SphinxDirective):
    """Render a results file as a table with its provenance line."""

    required_arguments = 1
    has_content = False

    def run(self):
        path = Path(self.env.srcdir) / self.arguments[0]
        self.env.note_dependency(str(path))
        try:
            data = results.read(path)
        except results.ResultsError as error:
            raise self.error(str(error)) from None
        columns = data["columns"]
        table = nodes.table(classes=["results-table"])
        table += nodes.title(text=data["title"])
        group = nodes.tgroup(cols=len(columns))
        table += group
        group.extend(nodes.colspec(colwidth=1) for _ in columns)
        head = nodes.thead()
        head += self.row(columns)
        body = nodes.tbody()
        body.extend(self.row([results.format_cell(cell) for cell in row]) for row in data["rows"])
        group += [head, body]
        note = nodes.paragraph(classes=["results-provenance"])
        text = results.provenance(data) + (" " + data["notes"] if data["notes"] else "")
        for index, part in enumerate(text.split("`")):  # `command` spans as literals
            note += nodes.literal(text=part) if index % 2 else nodes.Text(part)
        return [table, note]

    @staticmethod
    def row(cells):
        row = nodes.row()
        for cell in cells:
            entry = nodes.entry()
            entry += nodes.paragraph(text=str(cell))
            row += entry
        return row


def setup(app):
    """Register the directive."""
    app.add_directive("results-table", ResultsTable)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
