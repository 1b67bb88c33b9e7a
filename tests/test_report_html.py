"""`toolkit report` without an experiment: REPORT.md and report.html of every thesis table.

The HTML test renders the page in headless Chromium (Debian's ``chromium``; installed here with apt-get where
it is missing and this process may) and reads back the DOM: every thesis table is there and every image
loaded (the page's own script writes each image's natural width into ``#image-check``).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from toolkit.evaluation.thesis import ALL_THESIS_TABLES, TABLE_3_4
from toolkit.report import build_report
from toolkit.report.collect import NOT_REPRODUCED
from toolkit.report.sources import SECTIONS, Ours, Section

RESULTS = Path(__file__).resolve().parents[1] / "results"
INSTALL_TIMEOUT_S = 900  # apt-get update + install of chromium on a slow mirror
BROWSER_TIMEOUT_S = 120
VIRTUAL_TIME_MS = 10_000  # lets the page's load handler run before the DOM is dumped
# As the machine notes advise for a closed network and a root user (no sandbox, no background connections).
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync")


def _chromium_or_reason() -> tuple[str | None, str]:
    """The chromium executable, installing Debian's package if missing and possible; else why not."""
    found = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
    if found:
        return found, ""
    if shutil.which("apt-get") is None:
        return None, "chromium is not installed and there is no apt-get to install it"
    if os.geteuid() != 0:
        return None, "chromium is not installed and installing it with apt-get needs root"
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    try:
        for command in (["apt-get", "install", "-y", "chromium"],
                        ["apt-get", "update"], ["apt-get", "install", "-y", "chromium"]):
            done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=INSTALL_TIMEOUT_S)
            if done.returncode == 0 and shutil.which("chromium"):
                return shutil.which("chromium"), ""
    except (OSError, subprocess.TimeoutExpired) as error:
        return None, f"chromium could not be installed: {error}"
    return None, f"chromium could not be installed with apt-get: {done.stderr.strip()[-300:]}"


@pytest.fixture(scope="module")
def chromium() -> str:
    path, reason = _chromium_or_reason()
    if path is None:
        pytest.skip(reason)
    return path


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The report of the committed results, written into a temporary folder (the committed one untouched)."""
    md, page, _ = build_report(RESULTS, tmp_path_factory.mktemp("report"))
    return md, page


def _dump_dom(chromium: str, page: Path, profile: Path) -> str:
    done = subprocess.run(
        [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--allow-file-access-from-files",
         f"--virtual-time-budget={VIRTUAL_TIME_MS}", "--dump-dom", page.as_uri()],
        capture_output=True, text=True, timeout=BROWSER_TIMEOUT_S,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def test_html_has_every_table_and_no_broken_image(chromium: str, built: tuple[Path, Path], tmp_path: Path):
    dom = _dump_dom(chromium, built[1], tmp_path / "profile")
    shown = set(re.findall(r'<section class="thesis-table" id="[^"]+" data-table="([^"]+)"', dom))
    assert shown == {t.number for t in ALL_THESIS_TABLES}
    for table in ALL_THESIS_TABLES:
        assert f"Table {table.number}: {table.caption}".replace("&", "&amp;") in dom
    check = re.search(r'<pre id="image-check"[^>]*data-done="1"[^>]*>([^<]*)</pre>', dom)
    assert check, "the page's image check did not run"
    images = json.loads(check.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert len(images) == dom.count("<img "), "every image is in the check"
    assert images, "the committed results have figures"
    broken = [i["src"] for i in images if not i["complete"] or i["width"] == 0]
    assert not broken, f"broken images: {broken}"


def test_markdown_has_every_table_heading(built: tuple[Path, Path]):
    md = built[0].read_text(encoding="utf-8")
    for table in ALL_THESIS_TABLES:
        assert f"\n## Table {table.number}: {table.caption}\n" in md
    # the overview links each table to its heading
    assert "[3.4](#table-3-4)" in md and '<a id="table-3-4"></a>' in md
    if not (RESULTS / "adversarial" / "raft").exists():  # until the RAFT runs are committed
        raft = md[md.index("## Table 5.2"):]
        assert NOT_REPRODUCED in raft
        assert not re.search(r"\| \d+\.\d+ \| \[", raft), "no number of ours without its run"


def _data_rows(md: str, heading: str) -> list[list[str]]:
    block = md[md.index(heading):]
    end = re.search(r"\n##", block)  # the next heading ends the section
    block = block[: end.start()] if end else block
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in block.splitlines()
            if line.startswith("| ") and not line.startswith("| thesis row") and not line.startswith("| mark")]
    return [r for r in rows if len(r) == 8]


def test_a_missing_source_shows_not_reproduced_yet(tmp_path: Path):
    results = tmp_path / "results"
    run = results / "highway" / "comfort"
    run.mkdir(parents=True)
    pd.DataFrame([  # a committed aggregated.csv: the report copies its numbers, computes none
        {"style": "comfort", "metric": "collided_pct", "level": "seeds", "mean": 0.25, "ci_low": 0.125,
         "ci_high": 0.375, "n": 5, "method": "t"},
        {"style": "comfort", "metric": "avg_speed_mps", "level": "seeds", "mean": 23.94, "ci_low": float("nan"),
         "ci_high": float("nan"), "n": 1, "method": "t"},
        {"style": "comfort", "metric": "avg_speed_mps", "level": "episodes", "mean": 23.94, "ci_low": 23.91,
         "ci_high": 23.97, "n": 1000, "method": "t"},
    ]).to_csv(run / "aggregated.csv", index=False)
    (run / "run.json").write_text(json.dumps({"command": "toolkit highway --style comfort", "git_commit": "abc",
                                              "training_seeds": [0, 1], "timesteps_per_seed": 1000,
                                              "total_wall_time_s": 12.5}))
    section = Section(TABLE_3_4, "a test setting",
                      (Ours("Comfort", "highway/comfort", {"style": "comfort"}),
                       Ours("Aggressive", "highway/not-committed", {"style": "aggressive"})))
    md_path, _, index_path = build_report(results, sections=(section, *SECTIONS))
    md = md_path.read_text(encoding="utf-8")
    index = index_path.read_text(encoding="utf-8")  # each row of ours traced to its run folder, command, commit
    assert "| 3.4 | a test setting | Comfort | [highway/comfort](highway/comfort) | — | " \
           "`toolkit highway --style comfort` | abc |" in index
    assert "| 3.4 | a test setting | Aggressive | [highway/not-committed](highway/not-committed) | — | " \
           "`not committed` | — |" in index
    rows = {(r[0], r[2]): r for r in _data_rows(md, "### a test setting")}
    assert rows["Comfort", "Collision rate [%]"][3:7] == ["0.5", "0.2", "[0.1, 0.4]", "5 seeds (t)"]
    assert rows["Comfort", "Avg. speed [m/s]"][4:7] == ["23.9", "[23.9, 24.0]", "1000 episodes (t)"]  # 1 seed
    assert rows["Comfort", "Avg. ep. length [s]"][4] == "no episode_length_s in the run's aggregated.csv"
    assert rows["Aggressive", "Collision rate [%]"][3:5] == ["29.2", NOT_REPRODUCED]
    assert rows["Standard", "Collision rate [%]"][4] == NOT_REPRODUCED  # a thesis row no source fills
    assert "### a test setting (partly reproduced)" in md
    assert "`toolkit highway --style comfort`; commit abc" in md and "wall time 12.5 s" in md
    for table in ALL_THESIS_TABLES:  # nothing else is committed here: every real section is not reproduced yet
        assert f"## Table {table.number}: {table.caption}" in md
    for section in SECTIONS:
        assert f"### {section.setting} ({NOT_REPRODUCED})" in md
    ours = [r[4] for s in SECTIONS for r in _data_rows(md, f"### {s.setting} (")]
    assert ours and set(ours) == {NOT_REPRODUCED}


def test_toolkit_report_without_an_experiment_writes_the_report_and_index(tmp_path: Path,
                                                                         capsys: pytest.CaptureFixture[str]):
    from toolkit.cli import main

    run = tmp_path / "results" / SECTIONS[0].ours[0].run  # one run folder of the report's, its table not there yet
    run.mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({"command": "toolkit highway", "git_commit": "abc"}))
    assert main(["report", "--results", str(tmp_path / "results"), "--out", str(tmp_path / "out")]) == 0
    assert capsys.readouterr().out.split() == [str(tmp_path / "out" / name)
                                               for name in ("REPORT.md", "report.html", "INDEX.md")]
    assert NOT_REPRODUCED in (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
