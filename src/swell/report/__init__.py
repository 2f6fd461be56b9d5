"""Reports of scenario runs and sweeps: tables (terminal and Markdown), PNG figures, files.

- ``console_table(result)``: a ``rich`` table like Tables 4.2/4.3 for the terminal;
  ``torque_console_table(result)`` the joint torques of torque-level methods (Table 5.2);
- ``markdown_tables(result)``: the same numbers as Markdown tables;
- ``write_report(result, out_dir)``: the figures and ``report.md``, returning their paths;
- ``write_run(result, out_dir)``: everything ``swell run`` writes: ``metrics.json``,
  ``timeseries.npz``, ``robot.json``, ``report.md`` and the figures;
- ``swell.report.view.write_view(load_run_motion(run_dir), path)``: the 3-D view of a run folder
  (a Rerun recording, the optional ``view`` extra; ``swell view``);
- ``write_sweep(result, out_dir, metric)`` (``swell.report.sweep``): the files of a parameter
  sweep, ``sweep_console_table(result, metric)`` its terminal table.
"""

from swell.report.figures import write_figures
from swell.report.markdown import report_markdown, write_report
from swell.report.outputs import write_run
from swell.report.sweep import sweep_console_table, write_sweep
from swell.report.tables import console_table, markdown_tables
from swell.report.torque import torque_console_table

__all__ = [
    "console_table",
    "markdown_tables",
    "report_markdown",
    "sweep_console_table",
    "torque_console_table",
    "write_figures",
    "write_report",
    "write_run",
    "write_sweep",
]
