"""What each CLI command does, one function per command, so that cli.py stays flags-only.

Split by verb group: ``simulate`` (run, sweep), ``reproduce`` (the paper's studies, declared
in ``pipeline.studies``, and their printers), ``query`` (analyze, sql, runs, compare,
studies, verify, prune) and ``show`` (view, plot, report); ``common`` holds what they share.
This module re-exports the commands for cli.py and the ``acclab`` Python API.
"""

from __future__ import annotations

from pipeline.commands.common import (
    RunSummary,
    catalog,
    check_limit,
    parse_sets,
    parse_steps,
    progress_bar,
    readable_store,
    scenario_path,
    seed_range,
    selection_hint,
    show_run_summary,
    study_map,
    writable_store,
)
from pipeline.commands.hires import import_log, plot_pcd
from pipeline.commands.query import (
    analyze,
    analyze_topic,
    compare,
    export,
    list_runs,
    list_studies,
    prune,
    sql,
    verify,
)
from pipeline.commands.reproduce import reproduce
from pipeline.commands.show import (
    plot,
    report,
    view,
)
from pipeline.commands.simulate import (
    merge_flags,
    run_macro,
    run_micro,
    run_sumo,
    sweep,
    sweep_bar,
)

__all__ = [
    "RunSummary",
    "analyze",
    "analyze_topic",
    "catalog",
    "check_limit",
    "compare",
    "export",
    "import_log",
    "list_runs",
    "list_studies",
    "merge_flags",
    "parse_sets",
    "parse_steps",
    "plot",
    "plot_pcd",
    "progress_bar",
    "prune",
    "readable_store",
    "report",
    "reproduce",
    "run_macro",
    "run_micro",
    "run_sumo",
    "scenario_path",
    "seed_range",
    "selection_hint",
    "show_run_summary",
    "sql",
    "study_map",
    "sweep",
    "sweep_bar",
    "verify",
    "view",
    "writable_store",
]
