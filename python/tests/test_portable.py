"""What holds with or without gymnasium: copying and pickling environments (the copy goes on
exactly as the original would), ``with env:``, ``unwrapped``, ``np_random_seed``, cdacn's
EnvSpec and Box. test_gymnasium.py runs this file, test_env_api.py and test_vector.py again in
a subprocess of Debian's /usr/bin/python3 in which gymnasium cannot be imported
(CDACN_HIDE_GYMNASIUM, conftest.py), so that cdacn's fallback classes are tested as well."""
import copy
import dataclasses
import os
import pickle

import numpy as np
import pytest

import cdacn
from cdacn import spaces

HIDDEN = bool(os.environ.get("CDACN_HIDE_GYMNASIUM"))
NAMES = [e["name"] for e in cdacn.envs()]

# Gymnasium 1.x's EnvSpec fields, in its order (test_gymnasium.py holds this list to
# gymnasium.envs.registration.EnvSpec itself).
GYMNASIUM_ENVSPEC_FIELDS = ["id", "entry_point", "reward_threshold", "nondeterministic",
                            "max_episode_steps", "order_enforce", "disable_env_checker", "kwargs",
                            "namespace", "name", "version", "additional_wrappers",
                            "vector_entry_point"]


def test_gymnasium_is_there_or_hidden_as_asked():
    assert (spaces._gymnasium is None) == HIDDEN
    env = cdacn.make("acrobot")
    if HIDDEN:
        assert type(env.observation_space) is cdacn.Box
        assert type(env.spec) is cdacn.EnvSpec
        assert cdacn.register_with_gymnasium() == []
    else:
        assert type(env.observation_space) is not cdacn.Box


def test_envspec_has_gymnasiums_fields():
    assert [f.name for f in dataclasses.fields(cdacn.EnvSpec)] == GYMNASIUM_ENVSPEC_FIELDS
    spec = cdacn.EnvSpec("cdacn/Acrobot-v0")
    assert (spec.namespace, spec.name, spec.version) == ("cdacn", "Acrobot", 0)
    assert (spec.entry_point, spec.reward_threshold, spec.nondeterministic) == (None, None, False)
    assert (spec.max_episode_steps, spec.order_enforce, spec.disable_env_checker) == (None, True,
                                                                                      False)
    assert (spec.kwargs, spec.additional_wrappers, spec.vector_entry_point) == ({}, (), None)
    assert cdacn.EnvSpec("Plain").version is None
    with pytest.raises(ValueError, match="malformed"):
        cdacn.EnvSpec("not an id!")


def test_made_envs_spec():
    env = cdacn.make("bounce", observation="pixels", paddle_speed=2.0)
    spec = env.spec
    assert spec.id == "cdacn/Bounce-v0" and spec.entry_point == "cdacn:make"
    assert spec.max_episode_steps == 2000  # bounce's own limit (src/env/bounce/bounce.hpp)
    assert spec.kwargs == {"name": "bounce", "observation": "pixels", "frames": 4,
                           "paddle_speed": 2.0}
    assert spec.vector_entry_point == "cdacn.vector:VectorEnv"
    assert cdacn.make("acrobot", max_episode_steps=None).spec.max_episode_steps is None


def test_box_seed_returns_the_seed_as_gymnasiums_does():
    box = cdacn.Box(-1.0, 1.0, (3,))
    assert box.seed(7) == 7
    first = box.sample()
    box.seed(7)
    np.testing.assert_array_equal(box.sample(), first)
    drawn = box.seed()
    assert isinstance(drawn, int) and drawn >= 0
    again = box.sample()
    box.seed(drawn)
    np.testing.assert_array_equal(box.sample(), again)
    for bad in (-1, 1.5, "3"):
        with pytest.raises(ValueError, match="seed"):
            box.seed(bad)
    assert cdacn.Box(0, 3, (2,), np.int64, seed=1).sample().dtype == np.int64


def test_context_managers_and_unwrapped():
    with cdacn.make("acrobot") as env:
        assert env.unwrapped is env
        env.reset(seed=0)
        env.step([0.0])
    with pytest.raises(RuntimeError, match="close"):
        env.step([0.0])
    with cdacn.vector.make("acrobot", 2) as venv:
        assert venv.unwrapped is venv
        venv.reset(seed=0)
    assert venv.closed
    with pytest.raises(RuntimeError, match="close"):
        venv.step(np.zeros((2, 1)))


def test_np_random_seed_follows_a_seeded_reset():
    env = cdacn.make("pendulum")
    env.reset(seed=11)
    assert env.np_random_seed == 11
    venv = cdacn.vector.make("pendulum", 3)
    venv.reset(seed=12)
    assert venv.np_random_seed == 12
    venv.reset(seed=np.int64(13))
    assert venv.np_random_seed == 13
    venv.reset()  # no seed: unchanged, as in Gymnasium
    assert venv.np_random_seed == 13
    assert isinstance(cdacn.vector.make("pendulum", 2).np_random_seed, int)


# --- copy.deepcopy and pickle ---------------------------------------------------------------

def actions(n, dim, seed=0):
    return np.random.default_rng(seed).uniform(-1.2, 1.2, size=(n, dim))


def go_on(env, acts):
    """Steps through `acts`, resetting without a seed when an episode ends (the RNG stream)."""
    out, done = [], False
    for a in acts:
        if done:
            obs, _ = env.reset()
            out.append((obs, None, None, None))
        obs, r, te, tr, _ = env.step(a)
        out.append((obs, r, te, tr))
        done = te or tr
    return out


def assert_same_runs(a, b):
    assert len(a) == len(b)
    for (o1, r1, te1, tr1), (o2, r2, te2, tr2) in zip(a, b):
        np.testing.assert_array_equal(o1, o2)
        assert (r1, te1, tr1) == (r2, te2, tr2)


def twin_of(env, how):
    return copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
@pytest.mark.parametrize("observation", ["state", "pixels"])
@pytest.mark.parametrize("name", NAMES)
def test_a_copy_mid_episode_goes_on_exactly_as_the_original(name, observation, how):
    env = cdacn.make(name, observation=observation, max_episode_steps=6)
    env.reset(seed=3)
    dim = env.action_space.shape[0]
    for a in actions(4, dim, seed=1):
        env.step(a)
    twin = twin_of(env, how)
    assert type(twin) is type(env) and twin.elapsed_steps == env.elapsed_steps == 4
    np.testing.assert_array_equal(twin.physical_state, env.physical_state)
    assert twin.np_random_seed == env.np_random_seed == 3
    assert twin.spec == env.spec and twin.observation_space == env.observation_space
    # Through two time limits and the unseeded resets after them (the RNG stream goes on).
    later = actions(16, dim, seed=2)
    assert_same_runs(go_on(twin, later), go_on(env, later))
    assert env.np_random.random() == twin.np_random.random()


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copies_keep_the_call_order_state(how):
    fresh = twin_of(cdacn.make("acrobot"), how)
    with pytest.raises(RuntimeError, match=r"before reset\(\)"):
        fresh.step([0.0])
    ended = cdacn.make("pendulum", max_episode_steps=2)
    ended.reset(seed=0)
    ended.step([0.0])
    assert ended.step([0.0])[3]
    with pytest.raises(RuntimeError, match="episode ended"):
        twin_of(ended, how).step([0.0])
    closed = cdacn.make("bounce")
    closed.close()
    with pytest.raises(RuntimeError, match="close"):
        twin_of(closed, how).reset(seed=0)
    # A state set by hand stays checked: the copy refuses the overflowing step as the original.
    hand = cdacn.make("acrobot")
    hand.reset(seed=0, options={"state": [0.0, 0.0, 1e308, 1e308]})
    twin = twin_of(hand, how)
    for e in (hand, twin):
        with pytest.raises(ValueError, match="non-finite"):
            e.step([1.0])


def test_a_copy_is_independent_of_the_original():
    env = cdacn.make("acrobot")
    env.reset(seed=5)
    twin = copy.deepcopy(env)
    before = env.physical_state.copy()
    for _ in range(5):
        twin.step([1.0])
    np.testing.assert_array_equal(env.physical_state, before)
    assert env.elapsed_steps == 0 and twin.elapsed_steps == 5


def test_torque_actions_and_unlimited_envs_copy_too():
    env = cdacn.make("pendulum", actions="torque", max_episode_steps=-1)
    env.reset(seed=1)
    env.step([1.5])
    twin = pickle.loads(pickle.dumps(env))
    assert twin.action_scale == 2.0 and twin.max_episode_steps is None
    acts = actions(250, 1, seed=4) * 2
    run = go_on(twin, acts)
    assert_same_runs(run, go_on(env, acts))
    assert len(run) == 250 and not any(tr for *_, tr in run)  # past pendulum's 200: no limit
    assert env.elapsed_steps == 251


def test_a_corrupt_pickle_is_refused():
    state = cdacn.make("acrobot")._native.__getstate__()
    with pytest.raises(ValueError, match="not a pickled environment"):
        cdacn._envs.NativeEnv.__new__(cdacn._envs.NativeEnv).__setstate__((99,) + state[1:])
