"""One reproduction report of every thesis table: ``results/REPORT.md``, the static ``results/report.html``, and
``results/INDEX.md`` tracing each of its rows to a run folder, command and commit.

``toolkit report`` (no experiment) builds them from the committed files that :mod:`toolkit.report.sources`
names, so that moving a run folder means editing that list only.
"""

from __future__ import annotations

from pathlib import Path

from toolkit.errors import ToolkitError
from toolkit.report.collect import NOT_REPRODUCED, SectionResult, collect
from toolkit.report.index import INDEX_MD, render_index
from toolkit.report.inputs import results_folder
from toolkit.report.render import render_html, render_markdown
from toolkit.report.sources import REPORT_HTML, REPORT_MD, SECTIONS, Section


def build_report(results: Path, out: Path | None = None, sections: tuple[Section, ...] = SECTIONS) -> list[Path]:
    """Write ``REPORT.md``, ``report.html`` and ``INDEX.md`` into ``out`` (default: ``results``); returns the paths.

    A folder holding none of the run folders ``sections`` name is refused: its report would be empty pages."""
    collected = collect(results_folder(results), sections)
    runs = [run for s in collected for run in s.runs]
    if not any(run.meta for run in runs) and not any(row.reproduced for s in collected for row in s.rows):
        example = f" (the first: {results / runs[0].run})" if runs else ""
        raise ToolkitError(f"nothing to report under {results}: none of the run folders that "
                           f"toolkit/report/sources.py names is there{example}")
    out = results if out is None else out
    out.mkdir(parents=True, exist_ok=True)
    md, page = out / REPORT_MD, out / REPORT_HTML
    md.write_text(render_markdown(collected, results, md), encoding="utf-8")
    page.write_text(render_html(collected, results, page), encoding="utf-8")
    index = out / INDEX_MD
    index.write_text(render_index(collected), encoding="utf-8")
    return [md, page, index]


__all__ = ["NOT_REPRODUCED", "SECTIONS", "Section", "SectionResult", "build_report", "collect"]
