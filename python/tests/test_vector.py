"""cdacn.vector: N environments in C++ equal N single environments stepped one by one,
including across autoresets, in both autoreset modes and at any thread count."""
import numpy as np
import pytest

import cdacn

N = 5


def actions_for(step, n, dim=1):
    rng = np.random.default_rng(1000 + step)
    return rng.uniform(-1.2, 1.2, size=(n, dim))  # some outside [-1, 1]: clipped alike


def singles_next_step(name, observation, seeds, steps, **settings):
    """What Gymnasium's next-step autoreset does, with single envs."""
    envs = [cdacn.make(name, observation=observation, **settings) for _ in seeds]
    obs = [e.reset(seed=s)[0] for e, s in zip(envs, seeds)]
    done = [False] * len(envs)
    out = [(np.stack(obs), None, None, None)]
    for t in range(steps):
        acts = actions_for(t, len(envs))
        rows, rewards, terms, truncs = [], [], [], []
        for i, e in enumerate(envs):
            if done[i]:
                o, r, te, tr = e.reset()[0], 0.0, False, False
            else:
                o, r, te, tr, _ = e.step(acts[i])
            done[i] = te or tr
            rows.append(o)
            rewards.append(r)
            terms.append(te)
            truncs.append(tr)
        out.append((np.stack(rows), np.array(rewards), np.array(terms), np.array(truncs)))
    return out


def vector_run(venv, seed, steps):
    obs, info = venv.reset(seed=seed)
    assert info == {}
    out = [(obs, None, None, None)]
    for t in range(steps):
        obs, rew, term, trunc, _ = venv.step(actions_for(t, venv.num_envs))
        out.append((obs, rew, term, trunc))
    return out


def assert_same(a, b):
    assert len(a) == len(b)
    for (o1, r1, te1, tr1), (o2, r2, te2, tr2) in zip(a, b):
        np.testing.assert_array_equal(o1, o2)
        if r1 is not None:
            np.testing.assert_array_equal(r1, r2)
            np.testing.assert_array_equal(te1, te2)
            np.testing.assert_array_equal(tr1, tr2)


@pytest.mark.parametrize("name, observation", [("acrobot", "state"), ("bounce", "pixels"),
                                               ("acrobot-gymnasium", "state")])
def test_next_step_equals_single_envs(name, observation):
    seeds = [20 + i for i in range(N)]
    # A short time limit, so that every env goes through several autoresets.
    expected = singles_next_step(name, observation, seeds, 40, max_episode_steps=7)
    venv = cdacn.vector.make(name, N, threads=2, observation=observation, max_episode_steps=7)
    got = vector_run(venv, 20, 40)
    assert_same(got, expected)
    assert any(r[3].any() for r in got[1:])  # truncations happened


def test_thread_count_does_not_change_results():
    runs = [vector_run(cdacn.vector.make("bounce", 7, threads=t, max_episode_steps=9), 3, 50)
            for t in (1, 2, 3, 8)]
    for other in runs[1:]:
        assert_same(runs[0], other)


def test_same_step_autoreset_and_final_obs():
    seeds = [5 + i for i in range(N)]
    envs = [cdacn.make("pendulum", max_episode_steps=4) for _ in seeds]
    for e, s in zip(envs, seeds):
        e.reset(seed=s)
    venv = cdacn.vector.make("pendulum", N, threads=2, autoreset_mode="same_step",
                             max_episode_steps=4)
    venv.reset(seed=5)
    assert str(venv.metadata["autoreset_mode"]).lower().endswith("same_step")
    ended_once = False
    for t in range(12):
        acts = actions_for(t, N)
        obs, rew, term, trunc, infos = venv.step(acts)
        for i, e in enumerate(envs):
            o, r, te, tr, _ = e.step(acts[i])
            assert rew[i] == r and term[i] == te and trunc[i] == tr
            if te or tr:
                ended_once = True
                assert infos["_final_obs"][i]
                np.testing.assert_array_equal(infos["final_obs"][i], o)
                # Gymnasium's vector-info layout: a dict of the ending steps' (empty) infos.
                assert infos["final_info"] == {} and infos["_final_info"][i]
                o = e.reset()[0]
            elif "_final_obs" in infos:
                assert not infos["_final_obs"][i] and infos["final_obs"][i] is None
            np.testing.assert_array_equal(obs[i], o)
    assert ended_once


def test_spaces_are_gymnasium_vector_spaces():
    venv = cdacn.vector.make("acrobot", 8, threads=2)
    assert venv.num_envs == 8
    assert venv.single_observation_space.shape == (6,)
    assert venv.observation_space.shape == (8, 6)
    assert venv.single_action_space.shape == (1,)
    assert venv.action_space.shape == (8, 1)
    obs, _ = venv.reset(seed=0)
    assert obs.dtype == np.float32 and venv.observation_space.contains(obs)
    obs, rew, term, trunc, infos = venv.step(venv.action_space.sample())
    assert rew.dtype == np.float64 and rew.shape == (8,)
    assert term.dtype == np.bool_ and trunc.dtype == np.bool_
    assert infos == {}
    px = cdacn.vector.make("bounce", 3, observation="pixels")
    assert px.observation_space.shape == (3, 4, 84, 84)
    assert px.reset(seed=1)[0].dtype == np.uint8


def test_seed_forms():
    a = cdacn.vector.make("acrobot", 3)
    b = cdacn.vector.make("acrobot", 3)
    np.testing.assert_array_equal(a.reset(seed=10)[0], b.reset(seed=[10, 11, 12])[0])
    single = cdacn.make("acrobot")
    np.testing.assert_array_equal(a.reset(seed=[None, 4, 5])[0][1], single.reset(seed=4)[0])
    with pytest.raises(ValueError, match="3 environments"):
        a.reset(seed=[1, 2])
    with pytest.raises(ValueError, match=r"seed\[1\]"):
        a.reset(seed=[1, -2, 3])
    with pytest.raises(ValueError, match="beyond"):
        a.reset(seed=2**64 - 2)


def test_bad_batches_change_nothing():
    venv = cdacn.vector.make("acrobot", 4, threads=2)
    twin = cdacn.vector.make("acrobot", 4, threads=2)
    with pytest.raises(RuntimeError, match=r"before reset\(\)"):
        venv.step(np.zeros((4, 1)))
    venv.reset(seed=0)
    twin.reset(seed=0)
    bad = np.zeros((4, 1))
    bad[2, 0] = np.nan
    with pytest.raises(ValueError, match="environment 2 is not finite"):
        venv.step(bad)
    with pytest.raises(ValueError, match=r"shape \(3, 1\), expected \(4, 1\)"):
        venv.step(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="dtype"):
        venv.step(np.full((4, 1), "x"))
    np.testing.assert_array_equal(venv.step(np.ones((4, 1)))[0], twin.step(np.ones((4, 1)))[0])
    venv.close()
    with pytest.raises(RuntimeError, match="close"):
        venv.step(np.zeros((4, 1)))


@pytest.mark.parametrize("kwargs, message", [
    ({"num_envs": 0}, "num_envs"),
    ({"num_envs": 5000}, "num_envs"),
    ({"num_envs": 2, "threads": 0}, "threads"),
    ({"num_envs": 2, "threads": 1.5}, "threads must be an integer"),
    ({"num_envs": 2, "autoreset_mode": "never"}, "autoreset_mode"),
    ({"num_envs": 2, "dt": -1.0}, "dt"),
])
def test_bad_vector_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        cdacn.vector.make("acrobot", **kwargs)


def test_render_returns_each_envs_frame():
    venv = cdacn.vector.make("bounce", 2, render_mode="rgb_array")
    venv.reset(seed=0)
    frames = venv.render()
    assert len(frames) == 2 and frames[0].shape == (336, 336, 3)


def test_two_threads_stepping_one_vector_env_take_turns():
    """A step releases the GIL; two Python threads stepping one vector env used to hang in its
    worker pool (issue 28 item 4). Calls now take turns: none hangs, none is lost or torn, and
    the env ends where one thread making all the calls leaves it."""
    import threading

    zeros = np.zeros((64, 1))
    venv = cdacn.vector.make("acrobot", 64, threads=2)
    venv.reset(seed=0)
    errors = []

    def worker():
        try:
            for _ in range(1500):
                obs, rew, term, trunc, _ = venv.step(zeros)
                assert obs.shape == (64, 6) and rew.shape == (64,)
        except Exception as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=worker, daemon=True) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not any(t.is_alive() for t in threads), "a concurrent step hung"
    assert errors == []
    one = cdacn.vector.make("acrobot", 64, threads=2)
    one.reset(seed=0)
    for _ in range(3000):
        one.step(zeros)
    np.testing.assert_array_equal(venv.step(zeros)[0], one.step(zeros)[0])
