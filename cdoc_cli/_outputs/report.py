"""`report.md` of a batch: one page to show as a CI job summary.

Per problem: its sweep, Monte-Carlo and closed-loop tables, the alphas that failed with their
messages, the draws that did not replay, and links to its figures (relative to the
report, so the page works inside the uploaded results folder).

Every text that comes from a file (titles, names, messages, the configuration's name) is
written through `text`: control characters shown escaped (so no newline can forge a
heading or a row, no terminal escape reaches a log), HTML's `& < >` as entities and
Markdown's inline punctuation backslash-escaped, so it renders as the characters it is
and never as markup, HTML, a link or a comment.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import printable

SWEEP_COLUMNS = ("alpha", "status", "J", "J_s", "sensitivity", "tf", "error_estimate", "nodes")
MONTECARLO_COLUMNS = ("alpha", "samples", "J_mean", "J_std", "J_std_linear", "J_min",
                      "J_max", "tf_mean", "tf_std", "draws_failed")
CLOSED_LOOP_COLUMNS = ("alpha", "J_mean", "J_std", "J_std_linear", "effort_mean",
                       "track_mean", "sat_time_mean", "draws_failed")


_ENTITIES = {"&": "&amp;", "<": "&lt;", ">": "&gt;"}
_PUNCTUATION = frozenset("\\`*_[]()!|~{}#")


def text(value) -> str:
    """`value` as inert Markdown text (module docstring)."""
    shown = printable(str(value))
    return "".join(_ENTITIES.get(c) or (f"\\{c}" if c in _PUNCTUATION else c) for c in shown)


def markdown_table(frame, columns) -> list[str]:
    """The columns of `frame` that it has, as a Markdown table (numbers to 7 digits)."""
    shown = [c for c in columns if c in frame.columns]
    lines = ["| " + " | ".join(shown) + " |",
             "| " + " | ".join("---" if c == "status" else "---:" for c in shown) + " |"]
    for row in frame[shown].itertuples(index=False):
        lines.append("| " + " | ".join(_cell(v) for v in row) + " |")
    return lines


def _cell(value) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.7g}"
    return text(value)


def batch_report(outcomes, root: Path, title: str) -> str:
    """The Markdown text of report.md for the outcomes of one batch run in `root`."""
    from .._version import __version__

    failed = sum(len(o.failed) for o in outcomes)
    lines = [f"# {text(title)}", "",
             f"{len(outcomes)} problems, cdoc {__version__}: "
             + ("every alpha solved." if not failed else f"{failed} alpha not solved."), "",
             "| problem | alphas | solved | not solved | draws that did not replay |",
             "| --- | ---: | ---: | ---: | ---: |"]
    for outcome in outcomes:
        solutions = outcome.solutions
        draws = sum(sum(kinds.values()) for kinds in outcome.failed_draws.values())
        lines.append(f"| {text(outcome.study.spec.name)} | {len(solutions)} | "
                     f"{sum(s.solved for s in solutions)} | {len(outcome.failed)} | {draws} |")
    for outcome in outcomes:
        spec = outcome.study.spec
        lines += ["", f"## {text(spec.name)}: {text(spec.display_title)}", ""]
        if outcome.sweep is not None:  # a Table, or a multi-phase run's DataFrame
            sweep = outcome.sweep.to_frame() if hasattr(outcome.sweep, "to_frame") else \
                outcome.sweep
            mu0 = tuple(f"mu0_{q}" for q in spec.parameters)  # dJ/dp, per q
            joins = tuple(c for c in sweep.columns if c.startswith("t_"))  # phases' joins
            lines += ["Sweep:", ""] + markdown_table(sweep, SWEEP_COLUMNS[:5] + joins +
                                                     SWEEP_COLUMNS[5:6] + mu0 +
                                                     SWEEP_COLUMNS[6:])
        if outcome.summary is not None:
            lines += ["", "Monte-Carlo:", ""] + markdown_table(outcome.summary,
                                                               MONTECARLO_COLUMNS)
            lines += _violations(outcome.summary, "Limits broken by the draws")
        closed = getattr(outcome, "closed_summary", None)
        if closed is not None:
            lines += ["", "Closed loop (feedback):", ""] + markdown_table(
                closed, CLOSED_LOOP_COLUMNS)
            lines += _violations(closed, "Limits broken by the tracked flights")
        if outcome.failed:
            lines += ["", "Not solved:", ""]
            lines += [f"- alpha = {s.alpha:g}: {text(s.status)}" +
                      (f": {text(s.message)}" if s.message else "")
                      for s in outcome.failed]
        if outcome.failed_draws:
            lines += ["", "Draws that did not replay:", ""]
            lines += [f"- alpha = {alpha:g}: " + ", ".join(f"{count} {text(kind)}" for kind,
                                                           count in kinds.items())
                      for alpha, kinds in outcome.failed_draws.items()]
        figures = [Path(p) for p in outcome.written if str(p).endswith(".png")]
        if figures:
            links = [f"[{text(p.stem)}]({_link(p.relative_to(root).as_posix())})"
                     for p in figures if p.is_relative_to(root)]
            lines += ["", "Figures: " + ", ".join(links)]
    return "\n".join(lines) + "\n"


def _violations(summary, heading: str) -> list[str]:
    """The violation columns of a summary (violated_<c>, violation_max_<c>,
    violated_predicted_<c>; docs/robust-constraints.md) as a table, if it has any."""
    columns = ["alpha"] + [c for c in summary.columns if c.startswith(("violated_",
                                                                       "violation_max_"))]
    if len(columns) == 1:
        return []
    return ["", f"{heading} (share of the draws, largest excess, 1 - Phi(margin)):", ""] + \
        markdown_table(summary, columns)


def _link(relative: str) -> str:
    """A relative link target that stays one: only the characters cdoc's names have."""
    from urllib.parse import quote

    return quote(relative, safe="/._-")
