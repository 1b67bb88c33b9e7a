"""The committed records and code name no machine's absolute paths, and new runs record their command as a user
types it from the repository root (``toolkit ...``, paths inside the repository relative to it)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from toolkit import runinfo

REPO = Path(__file__).resolve().parents[1]
# What a clone holds and a user reads or reruns: the records, the docs, the code and the sweep files.
SCANNED = ("results/", "docs/", "toolkit/", "parking/", "benchmarks/", "sweeps/", "sumo_nets/", "tests/", ".ci/",
           "README.md", "pyproject.toml")
# A home, scratch or workspace folder of one machine; a path that merely contains such a word ("runs/tmp/") does not
# start with it.
MACHINE_PATH = re.compile(r"(?<![\w.~/-])/(?:work|root|home|tmp|Users|mnt)/[^\s\"'`)<>|]*")
# Files where an absolute machine path is the subject of a test: this file's examples of what the pattern finds.
ALLOWED = {"tests/test_records.py"}


def _tracked_text_files() -> list[str]:
    try:
        listed = subprocess.run(["git", "ls-files", "-z", "--", *SCANNED], cwd=REPO, capture_output=True,
                                check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the tracked files are unknown")
    return [name for name in listed.decode().split("\0") if name and name not in ALLOWED]


def test_no_tracked_file_names_an_absolute_machine_path() -> None:
    found = []
    for name in _tracked_text_files():
        data = (REPO / name).read_bytes()
        if b"\0" in data[:8192]:  # a model, parquet or image
            continue
        for number, line in enumerate(data.decode("utf-8", errors="replace").splitlines(), 1):
            found += [f"{name}:{number}: {match}" for match in MACHINE_PATH.findall(line)]
    assert found == [], f"{len(found)} absolute machine paths, e.g.:\n" + "\n".join(found[:20])


def test_the_pattern_finds_machine_paths_and_not_relative_ones() -> None:
    for text in ("/work/main/toolkit/cli.py adversarial", "--out /tmp/meas/w1", "(`/root/x`)", "'/home/u/a.pkl'"):
        assert MACHINE_PATH.search(text), text
    for text in ("runs/tmp/x", "results/work/a", "https://example.org/home/a", "--out runs/sweeps/x", "~/work/"):
        assert not MACHINE_PATH.search(text), text


@pytest.fixture
def no_recorded_command(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each test records its own command; the process's is restored afterwards."""
    monkeypatch.setattr(runinfo, "_COMMAND", None)


def test_a_command_run_by_its_script_path_records_toolkit_and_repository_relative_paths(
        no_recorded_command: None, monkeypatch: pytest.MonkeyPatch) -> None:
    out = REPO / "runs" / "highway" / "x"
    monkeypatch.setattr(sys, "argv", [str(REPO / "toolkit" / "cli.py"), "highway", "--seed", "0", "--out", str(out)])
    assert runinfo.command_line() == "toolkit highway --seed 0 --out runs/highway/x"


def test_a_recorded_command_names_paths_inside_the_repository_relative_to_it(no_recorded_command: None,
                                                                             tmp_path: Path) -> None:
    model = REPO / "results" / "highway" / "standard-maneuver" / "seed{seed}" / "model.zip"
    trial = REPO / "runs" / "sweeps" / "s" / "trials" / "parking_seed=0"  # a sweep trial's folder holds "="
    runinfo.record_command(["adversarial", "dynamic", "--victim", f"v0={model}", "--model", str(trial / "m.zip"),
                            f"--out={trial}", "--results", str(tmp_path), "--style", "comfort"])
    assert runinfo.command_line() == (
        "toolkit adversarial dynamic --victim 'v0=results/highway/standard-maneuver/seed{seed}/model.zip' "
        "--model runs/sweeps/s/trials/parking_seed=0/m.zip --out=runs/sweeps/s/trials/parking_seed=0 "
        f"--results {tmp_path} --style comfort")  # a folder outside the repository: the user's choice
