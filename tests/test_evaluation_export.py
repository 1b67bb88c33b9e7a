"""export_run and `toolkit export`: both formats round-trip the recorded table; bad inputs are ToolkitErrors; the
table goes to a file (replaced atomically), stdout, a pipe or /dev/null, never over a link, folder or device."""

import io
import os
import stat
import subprocess
import sys
import threading

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

from toolkit.cli import main
from toolkit.errors import ToolkitError
from toolkit.evaluation import EpisodeLog, export_run, read_episodes, read_table, record_episodes


class Metrics:
    """A tiny metrics class for CartPole: length, a bool and a float that may be NaN."""

    columns = ("length", "fell", "mean_angle")

    def reset(self):
        self.n, self.fell, self.angle = 0, False, 0.0

    def update(self, info, reward):
        self.n += 1
        self.fell = self.fell or bool(info.get("fell"))
        self.angle += info["angle"]

    def finish(self):
        return {"length": self.n, "fell": self.fell, "mean_angle": self.angle / self.n}


class Info(gym.Wrapper):
    def step(self, action):
        if self._seed == 2:
            raise RuntimeError('simulator died, lane "1"')
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {"angle": float(obs[2]), "fell": terminated}

    def reset(self, *, seed=None, options=None):
        self._seed = seed
        return self.env.reset(seed=seed, options=options)


@pytest.fixture
def run_dir(tmp_path):
    env = Info(gym.make("CartPole-v1"))
    rows = list(
        record_episodes(
            env, lambda obs: int(obs[2] > 0), Metrics(), 5, run_dir=tmp_path / "run", constants={"style": "x"}
        )
    )
    assert sum(bool(r["error"]) for r in rows) == 1
    return tmp_path / "run"


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_export_round_trips(run_dir, fmt):
    path = export_run(run_dir, fmt)
    assert path == run_dir / "export" / f"episodes.{fmt}" and path.is_file()
    original = read_episodes(run_dir)
    back = read_table(path)
    pd.testing.assert_frame_equal(back, original)
    assert back["fell"].dtype == "boolean" and back["fell"].isna().sum() == 1
    assert back.loc[back["seed"] == 2, "error"].item() == 'RuntimeError: simulator died, lane "1"'
    assert (back["error"] == "").sum() == 4
    assert back["style"].tolist() == ["x"] * 5
    assert not list(path.parent.glob("*.tmp"))


def test_parquet_readable_without_toolkit(run_dir):
    table = pd.read_parquet(export_run(run_dir, "parquet"))
    assert len(table) == 5 and table["seed"].tolist() == [0, 1, 2, 3, 4]
    assert str(table["fell"].dtype) == "boolean"


def test_export_to_chosen_path_and_format_case(run_dir, tmp_path):
    path = export_run(run_dir, " CSV ", out=tmp_path / "out" / "table.csv")
    assert path == tmp_path / "out" / "table.csv" and len(pd.read_csv(path)) == 5


def test_export_bad_inputs(run_dir, tmp_path):
    with pytest.raises(ToolkitError, match="unknown export format 'xlsx'; choose one of csv, parquet"):
        export_run(run_dir, "xlsx")
    with pytest.raises(ToolkitError, match="run folder .*nope does not exist"):
        export_run(tmp_path / "nope", "csv")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ToolkitError, match="no episodes recorded in"):
        export_run(tmp_path / "empty", "parquet")
    with pytest.raises(ToolkitError, match="no such table"):
        read_table(tmp_path / "missing.parquet")


def test_export_of_a_log_with_only_a_header(tmp_path):
    with EpisodeLog(tmp_path, ["seed", "error"]):
        pass
    table = read_table(export_run(tmp_path, "parquet"))
    assert list(table.columns) == ["seed", "error"] and table.empty


# `toolkit export` (toolkit.cli.main): where the table goes, and a chunked run merged in memory.

CHUNKS = {"seed0/eval/chunk000": (0, 1), "seed0/eval/chunk001": (2,), "seed1/eval/chunk000": (0, 1, 2)}


@pytest.fixture
def chunked_run(tmp_path):
    """A run folder as the experiments write it: per seed, its evaluation in chunk folders."""
    run = tmp_path / "chunked"
    for chunk, seeds in CHUNKS.items():
        with EpisodeLog(run / chunk, ["training_seed", "seed", "collided", "error"]) as log:
            for seed in seeds:
                log.append({"training_seed": int(chunk[4]), "seed": seed, "collided": seed == 1, "error": ""})
    return run


def _stdout_table(text: str) -> pd.DataFrame:
    return pd.read_csv(io.StringIO(text))


def test_export_of_a_chunked_run_merges_in_memory_and_writes_only_its_output(chunked_run, capsys):
    assert main(["export", str(chunked_run)]) == 0
    written = chunked_run / "export" / "episodes.csv"
    assert capsys.readouterr().out.strip() == str(written)
    assert sorted(p.relative_to(chunked_run).as_posix() for p in (chunked_run / "export").rglob("*")) == [
        "export/episodes.csv"]  # no export/merged/ copy of the chunks beside it
    table = pd.read_csv(written)
    assert sorted(zip(table["training_seed"], table["seed"], strict=True)) == [
        (0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2)]  # every chunk's rows, once


def test_chunks_merged_in_memory_keep_a_true_false_column_boolean_where_one_chunk_leaves_it_empty():
    from toolkit.evaluation.episode_log import concat_episodes

    empty = pd.DataFrame({"seed": [0], "collided": [np.nan]})  # a chunk whose episode recorded no value
    filled = pd.DataFrame({"seed": [1, 2], "collided": pd.array([True, False], dtype="boolean")})
    merged = concat_episodes([empty, filled])
    assert str(merged["collided"].dtype) == "boolean"  # as one CSV of the chunks reads (read_episodes)
    assert merged["collided"].isna().tolist() == [True, False, False]


def test_export_to_dash_streams_the_csv_to_stdout_and_writes_no_file(chunked_run, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["export", str(chunked_run), "--out", "-"]) == 0
    out = capsys.readouterr().out
    assert len(_stdout_table(out)) == 6 and out.startswith("training_seed,seed,collided,error\n")  # nothing else
    assert not (tmp_path / "-").exists() and not (chunked_run / "export").exists()


def test_export_to_dash_streams_parquet_as_binary(run_dir, tmp_path, monkeypatch, capsysbinary):
    monkeypatch.chdir(tmp_path)
    assert main(["export", str(run_dir), "--format", "parquet", "--out", "-"]) == 0
    assert len(pd.read_parquet(io.BytesIO(capsysbinary.readouterr().out))) == 5
    assert not (tmp_path / "-").exists()


def test_parquet_is_not_written_to_a_terminal(run_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    class Terminal(io.TextIOWrapper):
        def isatty(self):
            return True

    terminal = Terminal(io.BytesIO())
    monkeypatch.setattr("sys.stdout", terminal)
    assert main(["export", str(run_dir), "--format", "parquet", "--out", "-"]) == 2
    assert terminal.buffer.getvalue() == b"" and not (tmp_path / "-").exists()
    err = capsys.readouterr().err
    assert err.startswith("toolkit: error: parquet is binary") and len(err.splitlines()) == 1


def test_export_through_a_link_to_a_fifo_streams_into_it_and_keeps_link_and_fifo(run_dir, tmp_path):

    fifo, link = tmp_path / "pipe", tmp_path / "link.csv"
    os.mkfifo(fifo)
    link.symlink_to(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_bytes()), daemon=True)
    reader.start()
    try:
        assert main(["export", str(run_dir), "--out", str(link)]) == 0
    finally:
        reader.join(timeout=10)
        if reader.is_alive():  # nothing opened the fifo for writing: let the reader go
            os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
            reader.join(timeout=10)
    assert link.is_symlink() and os.readlink(link) == str(fifo) and stat.S_ISFIFO(fifo.lstat().st_mode)
    assert len(_stdout_table(received[0].decode())) == 5


def test_export_through_a_link_to_dev_null_keeps_the_link(run_dir, tmp_path, capsys):

    link = tmp_path / "discard.csv"
    link.symlink_to(os.devnull)
    assert main(["export", str(run_dir), "--out", str(link)]) == 0
    assert link.is_symlink() and os.readlink(link) == os.devnull
    assert capsys.readouterr().out == ""  # streamed: no file path to print


def test_export_through_a_link_to_a_file_replaces_the_file_and_keeps_the_link(run_dir, tmp_path):
    target, link = tmp_path / "tables" / "latest.csv", tmp_path / "latest.csv"
    target.parent.mkdir()
    target.write_text("old\n")
    link.symlink_to(target)
    assert main(["export", str(run_dir), "--out", str(link)]) == 0
    assert link.is_symlink() and len(pd.read_csv(target)) == 5
    assert not list(tmp_path.rglob("*.tmp"))


@pytest.mark.parametrize("kind, message", [("folder", "is a folder"), ("device", "is a character device")])
def test_export_refuses_a_folder_or_another_device_and_leaves_it(run_dir, tmp_path, capsys, kind, message):
    if kind == "folder":
        out = tmp_path / "tables"
        out.mkdir()
    else:  # a link to a device other than /dev/null (and not this process's stdout or stderr)
        out = tmp_path / "zero.csv"
        out.symlink_to("/dev/zero")
    assert main(["export", str(run_dir), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("toolkit: error: ") and message in err and str(out) in err and len(err.splitlines()) == 1
    assert out.is_dir() if kind == "folder" else out.is_symlink()
    assert not list(tmp_path.glob("*.tmp"))


def test_an_unwritable_out_is_one_line_and_leaves_no_temporary_file(run_dir, capsys):
    # /proc takes no new files, for root either (a folder's mode bits do not stop root)
    assert main(["export", str(run_dir), "--out", "/proc/episodes.csv"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("toolkit: error: cannot write /proc/episodes.csv") and len(err.splitlines()) == 1
    assert not os.path.exists("/proc/episodes.csv.tmp")


def test_export_to_dev_stdout_writes_into_the_stream_and_keeps_the_link(run_dir, tmp_path):

    command = [sys.executable, "-m", "toolkit.cli", "export", str(run_dir), "--out", "/dev/stdout"]
    piped = subprocess.run(command, capture_output=True, text=True)
    assert piped.returncode == 0, piped.stderr
    assert len(_stdout_table(piped.stdout)) == 5
    with open(tmp_path / "redirected.csv", "w") as redirected:  # `> redirected.csv`: stdout is a regular file
        assert subprocess.run(command, stdout=redirected, stderr=subprocess.PIPE).returncode == 0
    assert len(pd.read_csv(tmp_path / "redirected.csv")) == 5
    assert os.path.islink("/dev/stdout")
