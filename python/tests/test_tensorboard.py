"""The TensorBoard event file every run writes (docs/training.md, "TensorBoard"), read back with
TensorBoard's own EventAccumulator and multiplexer and compared with metrics.csv and timing.csv:
every value (as float32) and step, after a run straight through, after SIGTERM and
`cdacn train --resume`, after kill -9 (with the event file torn) and resume, and a grid's runs
by their directories."""
import csv
import os
import pathlib
import signal
import subprocess
import time

import numpy as np
import pytest

from tensorboard.backend.event_processing import event_accumulator
from tensorboard.backend.event_processing import event_file_loader
from tensorboard.backend.event_processing import plugin_event_multiplexer

EVENT_FILE = "events.out.tfevents.cdacn"
# The columns the evaluation measures; every other column but the iteration is under train/.
EVAL_COLUMNS = {"avg_reward", "avg_q", "eval_return", "mean_abs_action", "saturated_fraction"}
# A short pendulum run with 7 evaluation rows (0, 100, ..., 600) and checkpoints at 300.
SHORT = {"run.iterations": 600, "run.eval_every": 100, "run.eval_steps": 50,
         "agent.warmup": 64, "agent.batch_size": 32, "agent.eps_decay": 400,
         "agent.target_period": 100, "run.checkpoint_every": 300, "run.threads": 1}


def sets(overrides):
    args = []
    for k, v in overrides.items():
        args += ["--set", f"{k}={v}"]
    return args


def train_args(binary, out):
    return [str(binary), "train", "--preset", "quick", *sets(SHORT), "--out", str(out)]


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def tag_of(column):
    return ("eval/" if column in EVAL_COLUMNS else "train/") + column


def f32(text):
    return np.float32(float(text))


def same_float(got, text):
    want = f32(text)
    return (np.isnan(want) and np.isnan(got)) or np.float32(got) == want


def raw_events(run):
    return list(event_file_loader.EventFileLoader(str(run / EVENT_FILE)).Load())


def expect_events_match_csv(run):
    """The event file holds the file_version event and exactly one event per metrics.csv row,
    and TensorBoard reads every column's value at its step, plus timing.csv's wall seconds and
    the iterations/s. Returns the rows' events."""
    assert sorted(p.name for p in run.glob("events.out.tfevents.*")) == [EVENT_FILE]
    header, rows = read_csv(run / "metrics.csv")
    _, timing = read_csv(run / "timing.csv")
    steps = [int(r[0]) for r in rows]
    assert len(timing) == len(rows) and [int(t[0]) for t in timing] == steps

    # The file_version event (an event of its own: file_version and summary share a oneof),
    # then one event per row: none duplicated, none missing.
    version, *events = raw_events(run)
    assert version.file_version == "brain.Event:2" and not version.HasField("summary")
    assert [e.step for e in events] == steps
    assert all(e.HasField("summary") for e in events)

    acc = event_accumulator.EventAccumulator(str(run), size_guidance={event_accumulator.SCALARS: 0})
    acc.Reload()
    columns = [c for c in header if c != "iteration"]
    expected_tags = {tag_of(c) for c in columns} | {"speed/wall_seconds",
                                                     "speed/iterations_per_second"}
    assert set(acc.Tags()["scalars"]) == expected_tags
    for i, column in enumerate(header):
        if column == "iteration":
            continue
        scalars = acc.Scalars(tag_of(column))
        assert [s.step for s in scalars] == steps, column
        for s, row in zip(scalars, rows):
            assert same_float(s.value, row[i]), (column, s.step, s.value, row[i])
    wall = acc.Scalars("speed/wall_seconds")
    assert [s.step for s in wall] == steps
    assert all(same_float(s.value, t[1]) for s, t in zip(wall, timing))
    speed = acc.Scalars("speed/iterations_per_second")
    assert [s.step for s in speed] == steps[1:]
    for s, t0, t1 in zip(speed, timing, timing[1:]):
        want = (float(t1[0]) - float(t0[0])) / (float(t1[1]) - float(t0[1]))
        assert np.float32(s.value) == np.float32(want) and s.value > 0
    return events


@pytest.fixture(scope="module")
def straight(cdacn_binary, tmp_path_factory):
    out = tmp_path_factory.mktemp("tb") / "straight"
    subprocess.run(train_args(cdacn_binary, out), check=True, capture_output=True)
    return out


def test_a_run_writes_one_event_per_metrics_row(straight):
    _, rows = read_csv(straight / "metrics.csv")
    assert len(rows) == 7
    events = expect_events_match_csv(straight)
    walls = [e.wall_time for e in events]
    assert walls == sorted(walls) and abs(walls[-1] - time.time()) < 3600


def stopped_at(cdacn_binary, out, iteration, sig, tmp_path):
    """Starts a run that waits after `iteration` (CDACN_PAUSE_AT) and sends it `sig` there."""
    marker = tmp_path / f"paused-{out.name}"
    env = dict(os.environ, CDACN_PAUSE_AT=f"{iteration}:{marker}")
    proc = subprocess.Popen(train_args(cdacn_binary, out), env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not marker.exists():
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline, "the run never reached the pause"
        time.sleep(0.02)
    stopped = time.time()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err, stopped


def resume(cdacn_binary, out):
    subprocess.run([str(cdacn_binary), "train", "--resume", str(out)], check=True,
                   capture_output=True)


def test_sigterm_and_resume(straight, cdacn_binary, tmp_path):
    out = tmp_path / "term"
    code, err, stopped = stopped_at(cdacn_binary, out, 350, signal.SIGTERM, tmp_path)
    assert code == 128 + signal.SIGTERM, err
    assert [e.step for e in raw_events(out)[1:]] == [0, 100, 200, 300]
    resume(cdacn_binary, out)
    events = expect_events_match_csv(out)
    assert (out / "metrics.csv").read_bytes() == (straight / "metrics.csv").read_bytes()
    # The events written before the stop were kept (appended to, not rebuilt).
    assert all(e.wall_time <= stopped for e in events[:4])
    assert all(e.wall_time > stopped for e in events[4:])


def test_kill_9_with_a_torn_event_file_and_resume(straight, cdacn_binary, tmp_path):
    out = tmp_path / "killed"
    code, err, _ = stopped_at(cdacn_binary, out, 450, signal.SIGKILL, tmp_path)
    assert code == -signal.SIGKILL, err
    # Rows 0..400 are written, the checkpoint is at 300: the resume cuts row 400 and its event.
    assert [e.step for e in raw_events(out)[1:]] == [0, 100, 200, 300, 400]
    event_file = out / EVENT_FILE
    os.truncate(event_file, event_file.stat().st_size - 10)  # and the last record torn
    assert [e.step for e in raw_events(out)[1:]] == [0, 100, 200, 300]
    resume(cdacn_binary, out)
    expect_events_match_csv(out)
    assert (out / "metrics.csv").read_bytes() == (straight / "metrics.csv").read_bytes()


def test_a_grid_shows_its_runs_by_directory(cdacn_binary, tmp_path):
    grid = tmp_path / "grid"
    subprocess.run([str(cdacn_binary), "grid", "--envs", "pendulum", "--observation", "state",
                    "--rules", "G", "--arch", "consolidated", "--seed-list", "0,1", "--cpus", "2",
                    "--set", "run.iterations=300", "--set", "run.eval_every=100",
                    "--set", "run.eval_steps=50", "--set", "agent.warmup=64",
                    "--out", str(grid)], check=True, capture_output=True)
    runs = {f"pendulum-state/C-DACN-G/seed{k}" for k in (0, 1)}
    mux = plugin_event_multiplexer.EventMultiplexer()
    mux.AddRunsFromDirectory(str(grid))
    mux.Reload()
    assert set(mux.Runs()) == runs
    for run in runs:
        expect_events_match_csv(grid / run)
        assert "eval/avg_reward" in mux.GetAccumulator(run).Tags()["tensors"]
