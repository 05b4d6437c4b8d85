"""cdacn.train, cdacn.Policy and cdacn.read_metrics: the same trainer as the CLI (byte-equal
metrics.csv), Ctrl-C and callback errors checkpointing like the CLI, policies that act as
`cdacn eval` does, and bad inputs as Python exceptions."""
import contextlib
import json
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest

import cdacn

# A tiny pendulum run (tests/train/train_test.cpp's `tiny`): 600 iterations, evaluations every 200.
TINY = {"run.iterations": 600, "run.eval_every": 200, "run.eval_steps": 50, "agent.warmup": 64,
        "agent.batch_size": 32, "agent.eps_decay": 400, "agent.target_period": 100,
        "run.threads": 1}
LOGS = ("metrics.csv", "episodes.csv")


def cli_args(overrides):
    args = []
    for k, v in overrides.items():
        args += ["--set", f"{k}={v}"]
    return args


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("py") / "run"
    rows = []
    result = cdacn.train("quick", TINY, out=out, callback=rows.append)
    return out, result, rows


def test_train_equals_the_cli(tiny_run, cdacn_binary, tmp_path):
    out, result, _ = tiny_run
    assert result.finished and result.iterations == 600 and not result.already_finished
    cli_out = tmp_path / "cli"
    subprocess.run([str(cdacn_binary), "train", "--preset", "quick", *cli_args(TINY),
                    "--out", str(cli_out)], check=True, capture_output=True)
    for name in LOGS + ("config.toml",):
        assert (out / name).read_bytes() == (cli_out / name).read_bytes(), name


def test_callback_gets_the_metrics_rows(tiny_run):
    out, _, rows = tiny_run
    written = cdacn.read_metrics(out)
    assert [r["iteration"] for r in written] == [0, 200, 400, 600]
    assert len(rows) == len(written)
    for got, row in zip(rows, written):
        assert got["iteration"] == row["iteration"] and got["updates"] == row["updates"]
        # Every column of the table, and only those (plus timing.csv's wall_seconds).
        assert list(got) == cdacn.metrics_columns() + ["wall_seconds"]
        assert list(row) == cdacn.metrics_columns()
        for key in cdacn.metrics_columns():
            assert got[key] == pytest.approx(row[key], rel=1e-9, abs=1e-12, nan_ok=True), key
        assert got["wall_seconds"] >= 0
    episodes = cdacn.read_episodes(out)
    assert episodes[0]["episode"] == 0 and episodes[0]["length"] == 200


def test_metrics_columns_are_the_files_header(tiny_run):
    out, _, _ = tiny_run
    header = (out / "metrics.csv").read_text().splitlines()[0]
    assert header.split(",") == cdacn.metrics_columns()
    assert cdacn.metrics_columns()[:3] == ["iteration", "avg_reward", "avg_q"]
    integers = {c["name"] for c in cdacn._envs.metrics_columns() if c["integer"]}
    assert integers == {"iteration", "episodes", "updates"}
    assert all(isinstance(r["updates"], int) for r in cdacn.read_metrics(out))


def test_policy_acts_as_cdacn_eval(tiny_run, cdacn_binary):
    out, _, _ = tiny_run
    policy = cdacn.Policy.load(out)
    assert policy.env == "pendulum" and policy.observation == "state"
    assert policy.variant == "C-DACN-G"
    env = policy.make_env()
    # cdacn eval's protocol: reset(seed), greedy steps, reset() at episode ends.
    steps, seed = 300, 4
    obs, _ = env.reset(seed=seed)
    rewards, values, sizes = [], [], []
    for _ in range(steps):
        action = policy(obs)
        assert action.shape == (1,) and action.dtype == np.float32 and abs(action[0]) <= 1
        values.append(float(policy.value(obs)))
        sizes.append(abs(float(action[0])))
        obs, r, term, trunc, _ = env.step(action)
        rewards.append(r)
        if term or trunc:
            obs, _ = env.reset()
    cli = subprocess.run([str(cdacn_binary), "eval", "--run", str(out), "--steps", str(steps),
                          "--seed", str(seed)], check=True, capture_output=True, text=True)
    expected = json.loads(cli.stdout)
    assert np.mean(rewards) == pytest.approx(expected["avg_reward"], rel=1e-9)
    assert np.mean(values) == pytest.approx(expected["avg_q"], rel=1e-6)
    assert np.mean(sizes) == pytest.approx(expected["mean_abs_action"], rel=1e-6)
    assert np.mean(np.array(sizes) >= 0.99) == pytest.approx(expected["saturated_fraction"])


def test_policy_batches_and_checks_observations(tiny_run):
    out, _, _ = tiny_run
    policy = cdacn.Policy.load(out)
    batch = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 2.0]], dtype=np.float32)
    actions = policy(batch)
    assert actions.shape == (2, 1)
    np.testing.assert_array_equal(actions[1], policy(batch[1]))
    assert policy.value(batch).shape == (2,)
    with pytest.raises(ValueError, match=r"shape \(2,\), expected \(3,\)"):
        policy(np.zeros(2))
    with pytest.raises(ValueError, match="NaN"):
        policy(np.array([np.nan, 0, 0]))
    with pytest.raises(ValueError, match="dtype"):
        policy(np.array(["a", "b", "c"]))


def test_policy_predict_is_stable_baselines3s(tiny_run):
    out, _, _ = tiny_run
    policy = cdacn.Policy.load(out)
    env = policy.make_env()
    obs, _ = env.reset(seed=0)
    action, state = policy.predict(obs)
    assert state is None and action.shape == (1,) and action.dtype == np.float32
    np.testing.assert_array_equal(action, policy(obs))
    batch = np.stack([obs, env.step(action)[0]])
    actions, state = policy.predict(batch, state=("h",), episode_start=np.array([True, False]),
                                    deterministic=False)
    assert actions.shape == (2, 1) and state == ("h",)
    np.testing.assert_array_equal(actions, policy(batch))


def test_policy_load_checks_the_model(tiny_run, tmp_path):
    out, _, _ = tiny_run
    with pytest.raises(FileNotFoundError, match="'.*missing' does not exist"):
        cdacn.Policy.load(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no config.toml in '.*empty'"):
        cdacn.Policy.load(tmp_path / "empty")
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("config.toml", "model.pt", "model.pt.sha256"):
        (copy / name).write_bytes((out / name).read_bytes())
    model = bytearray((copy / "model.pt").read_bytes())
    model[len(model) // 2] ^= 1
    (copy / "model.pt").write_bytes(bytes(model))
    with pytest.raises(ValueError, match="sha256|SHA-256|checksum"):
        cdacn.Policy.load(copy)


def test_pixel_policy(tmp_path, cdacn_binary):
    out = tmp_path / "px"
    cdacn.train("acrobot-pixels", {"run.iterations": 40, "run.eval_every": 20,
                                   "run.eval_steps": 10, "agent.warmup": 16,
                                   "agent.batch_size": 8, "agent.replay_capacity": 200,
                                   "agent.eps_decay": 30, "run.threads": 1}, out=out)
    policy = cdacn.Policy.load(out)
    env = policy.make_env()
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, 84, 84)
    assert policy(obs).shape == (1,)
    assert policy(np.stack([obs, obs])).shape == (2, 1)
    with pytest.raises(ValueError, match="uint8"):
        policy(obs.astype(np.float32))
    # The Python env's frame stack (src/python/native_env.cpp) is the trainer's FrameStack:
    # cdacn eval's Q values over the same greedy steps (the stack's order changes Q) are ours.
    steps = 25
    obs, _ = env.reset(seed=3)
    rewards, values = [], []
    for _ in range(steps):
        values.append(float(policy.value(obs)))
        obs, r, *_ = env.step(policy(obs))
        rewards.append(r)
    cli = subprocess.run([str(cdacn_binary), "eval", "--run", str(out), "--steps", str(steps),
                          "--seed", "3"], check=True, capture_output=True, text=True)
    expected = json.loads(cli.stdout)
    assert np.mean(rewards) == pytest.approx(expected["avg_reward"], rel=1e-9)
    assert np.mean(values) == pytest.approx(expected["avg_q"], rel=1e-6)


def test_resolved_config_and_presets():
    text = cdacn.resolved_config("acrobot-state", {"agent.rule": "S", "agent.consolidated": False})
    assert 'rule = "S"' in text and "consolidated = false" in text
    assert "acrobot-pixels" in cdacn.presets()


@pytest.mark.parametrize("kwargs, error, message", [
    ({"preset": "atari"}, ValueError, "atari"),
    ({"overrides": {"agent.learning_rate": 1}}, ValueError, "learning_rate"),
    ({"overrides": {"agent.actor_lr": 0}}, ValueError, "actor_lr"),
    ({"overrides": {"agent.rule": "X"}}, ValueError, "rule"),
    ({"overrides": ["agent.rule=S"]}, ValueError, "overrides must be a dict"),
    ({"config": "/nonexistent/cfg.toml"}, ValueError, "cfg.toml"),
    ({"demonstrations": "/nonexistent/d.jsonl"}, ValueError, "d.jsonl"),
    ({"callback": 3}, ValueError, "callback must be callable"),
])
def test_bad_training_arguments(kwargs, error, message, tmp_path):
    kwargs.setdefault("out", tmp_path / "run")
    with pytest.raises(error, match=message):
        cdacn.train(**kwargs)
    assert not (tmp_path / "run").exists() or not any((tmp_path / "run").iterdir())


def test_out_is_required_and_never_overwritten(tmp_path):
    with pytest.raises(ValueError, match="out= is required"):
        cdacn.train("quick")
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="not empty|is not empty|holds"):
        cdacn.train("quick", TINY, out=taken)
    assert (taken / "notes.txt").read_text() == "mine"
    with pytest.raises(ValueError, match="resume= continues"):
        cdacn.train("quick", resume=taken, out=tmp_path / "x")
    for empty in ("", b""):
        with pytest.raises(ValueError, match="resume must be a path \\(got an empty one\\)"):
            cdacn.train(resume=empty)
        with pytest.raises(ValueError, match="out must be a path \\(got an empty one\\)"):
            cdacn.train("quick", out=empty)


def test_callback_error_checkpoints_and_resume_finishes_identically(tiny_run, tmp_path):
    out = tmp_path / "run"

    def stop_at_400(row):
        if row["iteration"] == 400:
            raise LookupError("stop here")

    with pytest.raises(LookupError, match="stop here"):
        cdacn.train("quick", TINY, out=out, callback=stop_at_400)
    assert (out / "checkpoint").is_dir() and not (out / "model.pt").exists()
    result = cdacn.train(resume=out)
    assert result.finished
    for name in LOGS:
        assert (out / name).read_bytes() == (tiny_run[0] / name).read_bytes(), name
    again = cdacn.train(resume=out)
    assert again.already_finished


def test_ctrl_c_writes_a_checkpoint(tiny_run, tmp_path):
    out = tmp_path / "run"
    script = textwrap.dedent(f"""
        import signal
        import sys
        # Python's own Ctrl-C handler, as an interactive interpreter has it (a job started in
        # the background inherits SIGINT ignored, and Python then leaves it ignored).
        signal.signal(signal.SIGINT, signal.default_int_handler)
        sys.path.insert(0, {str(pathlib.Path(cdacn.__file__).parents[1])!r})
        import cdacn
        def announce(row):
            if row["iteration"] == 200:
                print("evaluated", flush=True)
                sys.stdin.readline()  # the test sends SIGINT while we wait here
        try:
            cdacn.train("quick", {TINY!r}, out={str(out)!r}, callback=announce)
        except KeyboardInterrupt as e:
            print("interrupted:", *getattr(e, "__notes__", []), flush=True)
            sys.exit(3)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "evaluated"
    proc.send_signal(signal.SIGINT)
    proc.stdin.write("\n")
    proc.stdin.flush()
    rest, _ = proc.communicate(timeout=120)
    assert proc.returncode == 3, rest
    assert "checkpoint written" in rest and "resume=" in rest
    assert (out / "checkpoint").is_dir()
    assert cdacn.train(resume=out).finished
    for name in LOGS:
        assert (out / name).read_bytes() == (tiny_run[0] / name).read_bytes(), name


STOPS = (1 << (signal.SIGINT - 1)) | (1 << (signal.SIGTERM - 1))


def _blocked_stops(tid):
    for line in pathlib.Path(f"/proc/self/task/{tid}/status").read_text().splitlines():
        if line.startswith("SigBlk:"):
            return int(line.split()[1], 16) & STOPS
    raise AssertionError(f"no SigBlk line for thread {tid}")


@contextlib.contextmanager
def _stop_masks_seen(pause=0.0):
    """Samples, from a second thread, which of SIGINT and SIGTERM this thread blocks while the
    body runs (with both unblocked before it); yields the list of samples, and after the body
    appends this thread's mask at its end as the last item."""
    main = threading.get_native_id()
    mask = signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    seen, done = [], threading.Event()

    def sample():
        while not done.is_set():
            seen.append(_blocked_stops(main))
            done.wait(pause)

    sampler = threading.Thread(target=sample)
    sampler.start()
    try:
        yield seen
        end = _blocked_stops(main)
    finally:
        done.set()
        sampler.join()
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
    seen.append(end)


def test_training_holds_the_stop_signals_and_gives_them_back(tmp_path):
    # While an update runs, SIGINT and SIGTERM are blocked in the training thread (a stop signal
    # delivered inside oneDNN's gemm corrupts the heap: docs/training.md, "When a run
    # crashes"); after train() returns they are as they were.
    with _stop_masks_seen(pause=0.002) as seen:
        assert cdacn.train("quick", {**TINY, "run.iterations": 1500}, out=tmp_path / "run").finished
    assert seen.count(STOPS) > 10, f"{seen.count(STOPS)} of {len(seen)} samples had both blocked"
    assert seen[-1] == 0


def test_training_blocks_the_stop_signals_in_threads_torch_made_before_it(tmp_path):
    # A torch operation before cdacn.train makes OpenMP's pool (shared with cdacn's oneDNN)
    # with SIGINT and SIGTERM unblocked in its threads; those threads then run the run's
    # products, so a Ctrl-C could land inside oneDNN's gemm there. A fresh interpreter, so the
    # pool is made here, by torch.
    script = textwrap.dedent(f"""
        import json, pathlib, sys
        sys.path.insert(0, {str(pathlib.Path(cdacn.__file__).parents[1])!r})
        import torch
        STOPS = {STOPS}
        def masks():
            out = {{}}
            for task in pathlib.Path("/proc/self/task").iterdir():
                for line in (task / "status").read_text().splitlines():
                    if line.startswith("SigBlk:"):
                        out[int(task.name)] = int(line.split()[1], 16) & STOPS
            return out
        alone = set(masks())
        torch.set_num_threads(2)
        a = torch.randn(512, 512)
        (a @ a).sum()
        pool = sorted(set(masks()) - alone)
        made = {{t: m for t, m in masks().items() if t in pool}}
        import cdacn
        seen = []
        cdacn.train("quick", {{**{TINY!r}, "run.threads": 2}}, out={str(tmp_path / "run")!r},
                    callback=lambda row: seen.append(masks()))
        print(json.dumps({{"pool": pool, "made": made, "during": seen[-1]}}))
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["pool"], "torch made no thread: the case this test is for did not arise"
    assert set(report["made"].values()) == {0}, report  # the pool as torch made it
    during = {int(t): m for t, m in report["during"].items()}
    for tid in report["pool"]:
        if tid in during:  # a pool thread still alive while the run trains
            assert during[tid] == STOPS, f"thread {tid} left them unblocked: {report}"
    assert any(tid in during for tid in report["pool"]), report


def test_a_policy_holds_the_stop_signals_during_its_forward_pass(tiny_run):
    # The GIL is released only inside the forward pass, so the sampler runs there: blocked, and
    # unblocked again once the call returns.
    policy = cdacn.Policy.load(tiny_run[0])
    batch = np.zeros((4096, 3), dtype=np.float32)
    with _stop_masks_seen() as seen:
        for _ in range(200):
            policy(batch)
    assert seen.count(STOPS) > 0, f"none of {len(seen)} samples had both blocked"
    assert seen[-1] == 0


def test_read_metrics_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        cdacn.read_metrics(tmp_path / "none")
    with pytest.raises(FileNotFoundError, match="no metrics.csv"):
        cdacn.read_metrics(tmp_path)
    (tmp_path / "metrics.csv").write_text("iteration,avg_reward\n0,zero\n")
    with pytest.raises(ValueError, match="avg_reward = 'zero' is not a number"):
        cdacn.read_metrics(tmp_path)
    (tmp_path / "metrics.csv").write_text("iteration,avg_reward\n0\n")
    with pytest.raises(ValueError, match="fields"):
        cdacn.read_metrics(tmp_path)
