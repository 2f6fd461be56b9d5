"""Reports of a scenario run: tables (terminal and Markdown), PNG figures and ``report.md``.

- ``console_table(result)``: a ``rich`` table like Tables 4.2/4.3 for the terminal;
- ``markdown_tables(result)``: the same numbers as Markdown tables;
- ``write_report(result, out_dir)``: the figures and ``report.md``, returning their paths.
"""

from swell.report.figures import write_figures
from swell.report.markdown import report_markdown, write_report
from swell.report.tables import console_table, markdown_tables

__all__ = [
    "console_table",
    "markdown_tables",
    "report_markdown",
    "write_figures",
    "write_report",
]
