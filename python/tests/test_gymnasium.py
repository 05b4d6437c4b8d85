"""cdacn against the real Gymnasium (the pinned gymnasium of python/requirements.txt, in .venv):
its env checker, gymnasium.make and make_vec of every registered id, its wrappers, its vector
envs (SyncVectorEnv, AsyncVectorEnv) against cdacn.vector in every autoreset mode, and
cdacn/Pendulum-v1 against Gymnasium's own Pendulum-v1. The last test runs the portable tests
again without gymnasium (Debian's /usr/bin/python3, gymnasium hidden)."""
import dataclasses
import math
import os
import pathlib
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

import cdacn

try:
    import gymnasium
except ImportError:  # not a skip: this file is what holds cdacn to Gymnasium
    pytest.fail("test_gymnasium.py needs gymnasium: run the suite with .venv/bin/python "
                "(scripts/setup.sh installs python/requirements.txt's pinned gymnasium)",
                pytrace=False)
from gymnasium.utils.env_checker import check_env  # noqa: E402
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv  # noqa: E402

NAMES = [e["name"] for e in cdacn.envs()]
IDS = [cdacn.GYMNASIUM_IDS[n] for n in NAMES]
# The environments' own time limits (the max_episode_steps defaults in src/env/*/*.hpp; the
# Gymnasium preset of the acrobot is the acrobot's 500).
LIMITS = {"acrobot": 500, "acrobot-gymnasium": 500, "bounce": 2000, "pendulum": 200}
# One setting per environment, given as a keyword through gymnasium.make.
SETTINGS = {"acrobot": {"dt": 0.02}, "acrobot-gymnasium": {"torque_scale": 2.0},
            "bounce": {"paddle_speed": 2.0}, "pendulum": {"g": 9.81}}
TESTS = pathlib.Path(__file__).resolve().parent


def actions_for(step, n, dim=1, scale=1.0):
    rng = np.random.default_rng(1000 + step)
    return (rng.uniform(-1.2, 1.2, size=(n, dim)) * scale).astype(np.float32)


def assert_tree_equal(a, b, skip=()):
    """Equal vector infos: the same keys, arrays (with dtypes) and object arrays."""
    assert isinstance(a, dict) and isinstance(b, dict)
    assert sorted(a) == sorted(b), (sorted(a), sorted(b))
    for key in a:
        if key in skip:
            continue
        x, y = a[key], b[key]
        if isinstance(x, dict):
            assert_tree_equal(x, y, skip)
        elif isinstance(x, np.ndarray) and x.dtype == object:
            assert y.dtype == object and len(x) == len(y), key
            for u, v in zip(x, y):
                assert (u is None) == (v is None), key
                if u is not None:
                    np.testing.assert_array_equal(u, v)
        else:
            np.testing.assert_array_equal(x, y)
            assert np.asarray(x).dtype == np.asarray(y).dtype, key


def assert_vector_runs_equal(ours, theirs, steps, seed=7, scale=1.0, skip=()):
    """Steps both vector envs alike from reset(seed) and compares everything they return."""
    o1, i1 = ours.reset(seed=seed)
    o2, i2 = theirs.reset(seed=seed)
    np.testing.assert_array_equal(o1, o2)
    assert_tree_equal(i1, i2, skip)
    ended = 0
    n, dim = ours.action_space.shape
    for t in range(steps):
        acts = actions_for(t, n, dim, scale)
        r1, r2 = ours.step(acts), theirs.step(acts)
        for x, y in zip(r1[:4], r2[:4]):
            np.testing.assert_array_equal(x, y)
            assert x.dtype == y.dtype
        assert_tree_equal(r1[4], r2[4], skip)
        ended += int(np.sum(r1[2] | r1[3]))
    return ended


# --- Gymnasium's env checker, every env, observation and render mode ------------------------

@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
@pytest.mark.parametrize("observation", ["state", "pixels"])
@pytest.mark.parametrize("name", NAMES)
def test_check_env_with_its_render_check(name, observation, render_mode):
    env = cdacn.make(name, observation=observation, render_mode=render_mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=False)
    assert [str(w.message) for w in caught] == []
    registered = gymnasium.make(cdacn.GYMNASIUM_IDS[name], observation=observation,
                                render_mode=render_mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(registered.unwrapped, skip_render_check=False)
    # cdacn/Pendulum-v1's torques in [-2, 2] get the advice Gymnasium's Pendulum-v1 gets.
    assert [str(w.message) for w in caught] == (
        [] if name != "pendulum" else [str(w.message) for w in caught if "symmetric" in
                                       str(w.message)])


# --- gymnasium.make: ids, limits, keywords, render modes -------------------------------------

def test_every_environment_is_registered_with_its_limit_and_entry_points():
    for name, gid in zip(NAMES, IDS):
        spec = gymnasium.spec(gid)
        assert spec.max_episode_steps == LIMITS[name] == cdacn._envs.spec(name, [])[
            "max_episode_steps"]
        assert spec.entry_point == "cdacn:GymnasiumEnv"
        assert spec.vector_entry_point == "cdacn.vector:VectorEnv"
        assert spec.kwargs["name"] == name
    assert gymnasium.spec("cdacn/Pendulum-v1").kwargs == {"name": "pendulum", "actions": "torque"}
    fields = [f.name for f in dataclasses.fields(gymnasium.envs.registration.EnvSpec)]
    from test_portable import GYMNASIUM_ENVSPEC_FIELDS
    assert fields == GYMNASIUM_ENVSPEC_FIELDS


@pytest.mark.parametrize("name", NAMES)
def test_make_every_id_with_limit_render_mode_and_settings(name):
    gid = cdacn.GYMNASIUM_IDS[name]
    env = gymnasium.make(gid)
    assert isinstance(env.unwrapped, cdacn.GymnasiumEnv)
    assert env.spec.max_episode_steps == LIMITS[name]
    assert env.unwrapped.max_episode_steps is None  # the TimeLimit wrapper truncates
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info == {}

    env = gymnasium.make(gid, max_episode_steps=7, render_mode="rgb_array",
                         observation="pixels", frames=2, **SETTINGS[name])
    assert env.spec.max_episode_steps == 7
    for key, value in SETTINGS[name].items():
        assert env.unwrapped.config[key] == value and env.spec.kwargs[key] == value
    obs, _ = env.reset(seed=1)
    assert obs.shape == (2, 84, 84) and obs.dtype == np.uint8
    assert env.render().shape == (336, 336, 3)
    truncated = [env.step(env.action_space.sample())[3] for _ in range(7)]
    assert truncated == [False] * 6 + [True]
    assert isinstance(env.unwrapped, cdacn.GymnasiumEnv)
    assert env.unwrapped.spec.kwargs["observation"] == "pixels"


@pytest.mark.parametrize("name", ["acrobot", "pendulum"])
def test_a_long_limit_runs_past_the_envs_own(name):
    limit = LIMITS[name]
    env = gymnasium.make(cdacn.GYMNASIUM_IDS[name], max_episode_steps=10**6)
    env.reset(seed=0)
    for _ in range(limit + 100):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated and not truncated
    # -1: no TimeLimit at all, and no limit of the env's own.
    env = gymnasium.make(cdacn.GYMNASIUM_IDS[name], max_episode_steps=-1)
    env.reset(seed=0)
    assert not any(env.step(env.action_space.sample())[3] for _ in range(limit + 10))
    # The default: truncated at the env's own limit, exactly.
    env = gymnasium.make(cdacn.GYMNASIUM_IDS[name])
    env.reset(seed=0)
    flags = [env.step(env.action_space.sample())[3] for _ in range(limit)]
    assert flags == [False] * (limit - 1) + [True]


def test_time_aware_observation_reads_the_limit():
    env = gymnasium.wrappers.TimeAwareObservation(gymnasium.make("cdacn/Pendulum-v1"))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4,) and obs[-1] == 0
    assert env.step(env.action_space.sample())[0][-1] == 1
    # cdacn.make's envs say their limit in their spec too.
    direct = gymnasium.wrappers.TimeAwareObservation(cdacn.make("acrobot"))
    assert direct.reset(seed=0)[0].shape == (7,)


def test_rgb_array_list_collects_every_frame():
    env = gymnasium.make("cdacn/Bounce-v0", render_mode="rgb_array_list")
    assert isinstance(env, gymnasium.wrappers.RenderCollection)
    assert env.unwrapped.render_mode == "rgb_array"
    env.reset(seed=0)
    for _ in range(3):
        env.step(env.action_space.sample())
    frames = env.render()
    assert len(frames) == 4 and all(f.shape == (336, 336, 3) for f in frames)
    np.testing.assert_array_equal(frames[-1], env.unwrapped.render())
    # From a cdacn.make env's spec too (its entry point, cdacn:make, has the metadata).
    again = gymnasium.make(cdacn.make("acrobot").spec, render_mode="rgb_array_list")
    again.reset(seed=0)
    assert len(again.render()) == 1


def test_human_rendering_does_what_gymnasiums_pendulum_does(monkeypatch):
    """render_mode="human": Gymnasium adds its HumanRendering wrapper (pygame). Without pygame
    (not in .venv) both cdacn's and Gymnasium's own Pendulum-v1 raise DependencyNotInstalled
    at the first reset; with pygame, SDL's dummy driver keeps any window off the screen."""
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")

    def outcome(gid):
        env = gymnasium.make(gid, render_mode="human")
        try:
            env.reset(seed=0)
            env.step(env.action_space.sample())
            return env, None
        except Exception as e:  # noqa: BLE001 - compared below
            return env, type(e)
        finally:
            env.close()

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "The HumanRendering wrapper is being applied"
        ours, our_error = outcome("cdacn/Pendulum-v1")
        _, their_error = outcome("Pendulum-v1")
    assert our_error == their_error
    assert ours.render_mode == "human" and ours.unwrapped.render_mode == "rgb_array"
    try:
        import pygame  # noqa: F401
    except ImportError:
        assert our_error is gymnasium.error.DependencyNotInstalled


def test_bad_ids_and_settings_are_clear_errors():
    with pytest.raises(gymnasium.error.NameNotFound, match="Nope"):
        gymnasium.make("cdacn/Nope-v0")
    with pytest.raises(gymnasium.error.VersionNotFound):
        gymnasium.make("cdacn/Acrobot-v7")
    with pytest.raises(ValueError, match="no_such_setting"):
        gymnasium.make("cdacn/Acrobot-v0", no_such_setting=1)
    with pytest.raises(ValueError, match="dt"):
        gymnasium.make("cdacn/Acrobot-v0", dt=-1.0)
    with pytest.raises(ValueError, match="observation must be 'state' or 'pixels'"):
        gymnasium.make("cdacn/Bounce-v0", observation="rgb")
    with pytest.raises(ValueError, match="no_such_setting"):
        gymnasium.make_vec("cdacn/Acrobot-v0", 2, vectorization_mode="vector_entry_point",
                           no_such_setting=1)
    with pytest.raises(ValueError, match="max_episode_steps"):
        cdacn.make("acrobot", max_episode_steps=0)
    with pytest.raises(ValueError, match="bounce has no torque"):
        cdacn.make("bounce", actions="torque")
    with pytest.raises(ValueError, match="actions must be one of"):
        cdacn.vector.make("pendulum", 2, actions="newtons")
    with pytest.raises(ValueError, match="render_mode"):
        cdacn.make("acrobot", render_mode="human")  # gymnasium.make adds it, cdacn.make does not


# --- Gymnasium's wrappers around cdacn envs --------------------------------------------------

def test_standard_wrappers():
    wrappers = gymnasium.wrappers
    env = wrappers.RecordEpisodeStatistics(wrappers.TimeLimit(cdacn.make("pendulum"), 5))
    env.reset(seed=0)
    for _ in range(5):
        *_, info = env.step(env.action_space.sample())
    assert info["episode"]["l"] == 5

    stacked = wrappers.FrameStackObservation(cdacn.make("acrobot"), 3)
    obs, _ = stacked.reset(seed=0)
    assert obs.shape == (3, 6) and stacked.observation_space.contains(obs)
    assert stacked.step(np.array([0.5], np.float32))[0].shape == (3, 6)

    # RescaleAction to [-2, 2]: 2 is cdacn's 1, exactly.
    rescaled = wrappers.RescaleAction(cdacn.make("acrobot"), np.float32(-2), np.float32(2))
    plain = cdacn.make("acrobot")
    rescaled.reset(seed=4)
    plain.reset(seed=4)
    for a in (2.0, -2.0, 0.0):
        np.testing.assert_array_equal(rescaled.step(np.array([a], np.float32))[0],
                                      plain.step(np.array([a / 2], np.float32))[0])

    normalized = wrappers.NormalizeObservation(cdacn.make("bounce"))
    normalized.reset(seed=0)
    for _ in range(10):
        obs = normalized.step(normalized.action_space.sample())[0]
    assert obs.shape == (5 + 2,) and np.all(np.isfinite(obs))  # state_blocks = counts

    pixels = wrappers.RecordEpisodeStatistics(gymnasium.make("cdacn/Bounce-v0",
                                                             observation="pixels",
                                                             max_episode_steps=3))
    pixels.reset(seed=0)
    for _ in range(3):
        *_, truncated, info = pixels.step(pixels.action_space.sample())
    assert truncated and info["episode"]["l"] == 3


@pytest.mark.parametrize("observation", ["state", "pixels"])
def test_a_wrapped_env_copies_and_pickles_mid_episode(observation):
    """gymnasium.make's wrappers (TimeLimit with its counter, OrderEnforcing, the checker)
    around a cdacn env: the copy goes on exactly as the original, through the limit and the
    unseeded reset after it."""
    import copy
    import pickle
    env = gymnasium.make("cdacn/Bounce-v0", observation=observation, max_episode_steps=5)
    env.reset(seed=2)
    for t in range(3):
        env.step(actions_for(t, 1)[0])
    twins = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]

    def go_on(e):
        out = []
        for t in range(3, 12):
            obs, r, te, tr, _ = e.step(actions_for(t, 1)[0])
            out.append((obs, r, te, tr))
            if te or tr:
                out.append((e.reset()[0], None, None, None))
        return out

    original = go_on(env)
    assert sum(1 for x in original if x[3]) == 2  # truncated at 5, and 5 steps later
    for twin in twins:
        for (o1, *rest1), (o2, *rest2) in zip(go_on(twin), original, strict=True):
            np.testing.assert_array_equal(o1, o2)
            assert rest1 == rest2


# --- Vector envs: Gymnasium's SyncVectorEnv / AsyncVectorEnv against cdacn.vector -----------

MODES = [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP]


@pytest.mark.parametrize("mode", MODES, ids=["next_step", "same_step"])
@pytest.mark.parametrize("name, observation", [("acrobot", "state"), ("bounce", "pixels"),
                                               ("acrobot-gymnasium", "state")])
def test_sync_vector_env_equals_cdacn_vector(name, observation, mode):
    n = 3
    theirs = SyncVectorEnv([lambda: cdacn.make(name, observation=observation,
                                               max_episode_steps=5)] * n, autoreset_mode=mode)
    ours = cdacn.vector.make(name, n, observation=observation, max_episode_steps=5,
                             autoreset_mode=mode)
    assert ours.metadata["autoreset_mode"] == theirs.metadata["autoreset_mode"] == mode
    assert ours.observation_space == theirs.observation_space
    assert ours.action_space == theirs.action_space
    assert assert_vector_runs_equal(ours, theirs, 12) >= n  # every env ended at least once


@pytest.mark.parametrize("mode", MODES, ids=["next_step", "same_step"])
def test_async_vector_env_equals_cdacn_vector(mode):
    """AsyncVectorEnv pickles the env factories into its worker processes."""
    n = 2
    theirs = AsyncVectorEnv([lambda: cdacn.make("bounce", observation="pixels",
                                                max_episode_steps=4)] * n,
                            autoreset_mode=mode)
    try:
        ours = cdacn.vector.make("bounce", n, observation="pixels", max_episode_steps=4,
                                 autoreset_mode=mode)
        assert assert_vector_runs_equal(ours, theirs, 9) >= n
    finally:
        theirs.close()


def test_same_step_infos_are_gymnasiums_layout():
    n = 4
    ours = cdacn.vector.make("pendulum", n, autoreset_mode="same_step", max_episode_steps=3)
    ours.reset(seed=0)
    ours.step(np.zeros((n, 1)))
    ours.step(np.zeros((n, 1)))
    _, _, _, truncated, infos = ours.step(np.zeros((n, 1)))
    assert truncated.all()
    assert sorted(infos) == ["_final_info", "_final_obs", "final_info", "final_obs"]
    assert infos["final_info"] == {} and infos["_final_info"].dtype == np.bool_
    assert infos["_final_info"].all() and infos["final_obs"].dtype == object
    assert ours.step(np.zeros((n, 1)))[4] == {}


def test_disabled_autoreset_with_reset_masks_equals_sync_vector_env():
    n = 3
    theirs = SyncVectorEnv([lambda: cdacn.make("pendulum", max_episode_steps=4)] * n,
                           autoreset_mode=AutoresetMode.DISABLED)
    ours = cdacn.vector.make("pendulum", n, max_episode_steps=4, autoreset_mode="disabled")
    assert ours.metadata["autoreset_mode"] is AutoresetMode.DISABLED
    np.testing.assert_array_equal(ours.reset(seed=3)[0], theirs.reset(seed=3)[0])
    # Stagger the episodes: env 1 is reset after its second step, env 2 after its third.
    for t in range(14):
        acts = actions_for(t, n)
        r1, r2 = ours.step(acts), theirs.step(acts)
        for x, y in zip(r1[:4], r2[:4]):
            np.testing.assert_array_equal(x, y)
        mask = r1[2] | r1[3]
        if t == 1:
            mask[1] = True
        if mask.any():
            o1, i1 = ours.reset(options={"reset_mask": mask.copy()})
            o2, i2 = theirs.reset(options={"reset_mask": mask.copy()})
            np.testing.assert_array_equal(o1, o2)
            assert i1 == i2 == {}
    # A seeded masked reset seeds only the chosen envs (seed + i).
    mask = np.array([False, True, False])
    np.testing.assert_array_equal(ours.reset(seed=50, options={"reset_mask": mask})[0],
                                  theirs.reset(seed=50, options={"reset_mask": mask.copy()})[0])


def test_disabled_autoreset_refuses_to_step_an_ended_env():
    venv = cdacn.vector.make("pendulum", 2, max_episode_steps=1, autoreset_mode="disabled")
    twin = cdacn.vector.make("pendulum", 2, max_episode_steps=1, autoreset_mode="disabled")
    venv.reset(seed=0)
    twin.reset(seed=0)
    assert venv.step(np.zeros((2, 1)))[3].all()
    twin.step(np.zeros((2, 1)))
    with pytest.raises(RuntimeError, match="environment 0 ended and autoreset is disabled"):
        venv.step(np.zeros((2, 1)))
    # Gymnasium's SyncVectorEnv refuses too (an assertion).
    sync = SyncVectorEnv([lambda: cdacn.make("pendulum", max_episode_steps=1)] * 2,
                         autoreset_mode=AutoresetMode.DISABLED)
    sync.reset(seed=0)
    sync.step(np.zeros((2, 1)))
    with pytest.raises(AssertionError):
        sync.step(np.zeros((2, 1)))
    # Nothing moved: after resetting env 0 only, env 1 is still refused.
    venv.reset(options={"reset_mask": np.array([True, False])})
    with pytest.raises(RuntimeError, match="environment 1"):
        venv.step(np.zeros((2, 1)))
    obs, _ = venv.reset(options={"reset_mask": np.array([False, True])})
    twin.reset(options={"reset_mask": np.array([True, True])})
    np.testing.assert_array_equal(venv.step(np.ones((2, 1)))[0], twin.step(np.ones((2, 1)))[0])


def test_reset_mask_is_checked_as_sync_vector_env_checks_it():
    ours = cdacn.vector.make("acrobot", 2)
    theirs = SyncVectorEnv([lambda: cdacn.make("acrobot")] * 2)
    ours.reset(seed=0)
    theirs.reset(seed=0)
    for bad, error in [([True, False], TypeError), (np.array([True]), ValueError),
                       (np.array([1, 0]), TypeError), (np.array([False, False]), ValueError)]:
        for venv in (ours, theirs):
            with pytest.raises(error, match="reset_mask"):
                venv.reset(options={"reset_mask": bad})
    with pytest.raises(ValueError, match="unknown reset option"):
        ours.reset(options={"state": [0, 0, 0, 0]})
    before = ours.reset(seed=4)[0]
    after = ours.reset(options={"reset_mask": np.array([False, True])})[0]
    np.testing.assert_array_equal(after[0], before[0])  # env 0 kept its episode
    # next_step mode: a masked reset clears the pending autoreset, as in SyncVectorEnv.
    a = cdacn.vector.make("pendulum", 2, max_episode_steps=1)
    b = SyncVectorEnv([lambda: cdacn.make("pendulum", max_episode_steps=1)] * 2)
    for venv in (a, b):
        venv.reset(seed=1)
        venv.step(np.zeros((2, 1)))
    mask = np.array([True, False])
    np.testing.assert_array_equal(a.reset(options={"reset_mask": mask})[0],
                                  b.reset(options={"reset_mask": mask.copy()})[0])
    for x, y in zip(a.step(np.ones((2, 1)))[:4], b.step(np.ones((2, 1)))[:4]):
        np.testing.assert_array_equal(x, y)


def test_autoreset_mode_spellings():
    for mode, name in [(AutoresetMode.SAME_STEP, "same_step"), ("SameStep", "same_step"),
                       (AutoresetMode.DISABLED, "disabled"), ("next_step", "next_step"),
                       (AutoresetMode.NEXT_STEP.value, "next_step")]:
        venv = cdacn.vector.make("acrobot", 1, autoreset_mode=mode)
        assert venv.autoreset_mode == name
        assert venv.metadata["autoreset_mode"] is AutoresetMode(AutoresetMode[name.upper()])
    with pytest.raises(ValueError, match="autoreset_mode"):
        cdacn.vector.make("acrobot", 1, autoreset_mode="sometimes")


def test_np_random_seed_as_gymnasiums_vector_env():
    venv = cdacn.vector.make("acrobot", 2)
    venv.reset(seed=21)
    assert venv.np_random_seed == 21


# --- make_vec and the vector entry point -----------------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_make_vec_vector_entry_point_equals_sync(name):
    gid = cdacn.GYMNASIUM_IDS[name]
    fast = gymnasium.make_vec(gid, 3, vectorization_mode="vector_entry_point",
                              max_episode_steps=6)
    assert isinstance(fast, cdacn.vector.VectorEnv)
    assert fast.spec.id == gid and fast.max_episode_steps == 6
    sync = gymnasium.make_vec(gid, 3, vectorization_mode="sync", max_episode_steps=6)
    assert fast.single_action_space == sync.single_action_space
    assert fast.single_observation_space == sync.single_observation_space
    scale = 2.0 if name == "pendulum" else 1.0  # cdacn/Pendulum-v1 takes torques
    # acrobot-gymnasium's goal and the time limit can coincide at one step, where Gymnasium's
    # TimeLimit says truncated as well as terminated and cdacn's limit only terminated: the
    # seeds here never reach the goal in 20 steps.
    assert assert_vector_runs_equal(fast, sync, 20, scale=scale) >= 3
    sync.close()


def test_make_vec_defaults_to_the_vector_entry_point_with_the_envs_limit():
    venv = gymnasium.make_vec("cdacn/Pendulum-v1", 2)
    assert isinstance(venv, cdacn.vector.VectorEnv)
    assert venv.max_episode_steps == 200 and venv.single_action_space.high[0] == 2.0
    venv.reset(seed=0)
    flags = [venv.step(np.zeros((2, 1), np.float32))[3].all() for _ in range(200)]
    assert flags == [False] * 199 + [True]
    # make_vec's async mode pickles its factory (gymnasium.make of the id) into processes.
    async_env = gymnasium.make_vec("cdacn/Pendulum-v1", 2, vectorization_mode="async",
                                   max_episode_steps=3)
    try:
        fast = gymnasium.make_vec("cdacn/Pendulum-v1", 2, max_episode_steps=3)
        assert assert_vector_runs_equal(fast, async_env, 7, scale=2.0) >= 2
    finally:
        async_env.close()
    # SAME_STEP through make_vec's keywords too, with Gymnasium's enum.
    same = gymnasium.make_vec("cdacn/Acrobot-v0", 2, autoreset_mode=AutoresetMode.SAME_STEP,
                              max_episode_steps=2)
    assert same.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP


def test_vector_wrappers():
    vw = gymnasium.wrappers.vector
    ours = vw.RecordEpisodeStatistics(cdacn.vector.make("acrobot", 3, max_episode_steps=4))
    theirs = vw.RecordEpisodeStatistics(
        SyncVectorEnv([lambda: cdacn.make("acrobot", max_episode_steps=4)] * 3))
    assert assert_vector_runs_equal(ours, theirs, 9, skip=("t",)) >= 3
    normalized = vw.NormalizeObservation(
        gymnasium.make_vec("cdacn/Bounce-v0", 4, vectorization_mode="vector_entry_point"))
    normalized.reset(seed=0)
    for _ in range(10):
        obs = normalized.step(normalized.action_space.sample())[0]
    assert obs.shape == (4, 7) and np.all(np.isfinite(obs))  # state_blocks = counts
    clipped = vw.ClipAction(cdacn.vector.make("acrobot", 2))
    clipped.reset(seed=0)
    assert clipped.step(np.full((2, 1), 5.0))[0].shape == (2, 6)


# --- cdacn/Pendulum-v1 is Gymnasium's Pendulum-v1 -------------------------------------------

@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_pendulum_v1_equals_gymnasiums_step_for_step(dtype):
    """cdacn's pendulum is Pendulum-v1's physics (docs/env/pendulum.md); cdacn/Pendulum-v1 takes
    its actions (torques in [-2, 2]). The initial state comes from each one's own RNG, so
    cdacn's is set to Gymnasium's; then every observation and flag is equal, bit for bit, and
    every reward to round-off, actions outside [-2, 2] included (both clip). The reward's
    round-off: Gymnasium adds 0.1 * (thdot**2) and 0.001 * (u**2) where cdacn multiplies left to
    right (a few 1e-16), and squares a float32 torque in float32 (0.001 u^2 2**-24 at most)."""
    # Gymnasium's sin and cos are numpy's: libm's, as cdacn's are (conftest.py turns numpy's
    # AVX-512 loops off, whose sin differs from libm's in the last bits).
    x = np.random.default_rng(0).uniform(-20, 20, 1000)
    assert all(np.sin(x) == [math.sin(v) for v in x]), \
        "numpy's sin is not libm's here (AVX-512 loops on? see conftest.py)"
    theirs = gymnasium.make("Pendulum-v1")
    ours = gymnasium.make("cdacn/Pendulum-v1")
    assert ours.action_space == theirs.action_space
    assert ours.observation_space == theirs.observation_space
    assert ours.spec.max_episode_steps == theirs.spec.max_episode_steps == 200
    for seed in (0, 1):
        o2, _ = theirs.reset(seed=seed)
        o1, _ = ours.reset(seed=seed, options={"state": theirs.unwrapped.state})
        np.testing.assert_array_equal(o1, o2)
        rng = np.random.default_rng(seed)
        for t in range(200):
            a = rng.uniform(-2.5, 2.5, size=1).astype(dtype)
            s1, s2 = ours.step(a), theirs.step(a)
            np.testing.assert_array_equal(s1[0], s2[0])
            assert s1[2:4] == s2[2:4], t
            u = float(np.clip(a[0], -2, 2))
            float32_square = 0.001 * u * u * 2**-24 if dtype == np.float32 else 0.0
            assert abs(s1[1] - s2[1]) <= 1e-14 * abs(s2[1]) + 1e-15 + float32_square, t
        assert s1[3] and s2[3]
    # cdacn's own pendulum keeps its [-1, 1] interface: torque 2a.
    native = cdacn.make("pendulum")
    assert native.action_space.high[0] == 1.0
    native.reset(seed=0, options={"state": [0.5, 0.0]})
    torque = cdacn.make("pendulum", actions="torque")
    torque.reset(seed=0, options={"state": [0.5, 0.0]})
    np.testing.assert_array_equal(native.step([0.75])[0], torque.step([1.5])[0])


# --- Without gymnasium --------------------------------------------------------------------------

def test_the_portable_tests_pass_without_gymnasium():
    """Debian's /usr/bin/python3 has no gymnasium (Debian 12 does not package it); the test
    hides it as well (CDACN_HIDE_GYMNASIUM, conftest.py) in case one was installed there."""
    python = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable
    env = dict(os.environ, CDACN_HIDE_GYMNASIUM="1")
    files = [str(TESTS / f) for f in ("test_portable.py", "test_env_api.py", "test_vector.py")]
    run = subprocess.run([python, "-m", "pytest", "-q", "-p", "no:cacheprovider", *files],
                         capture_output=True, text=True, env=env, cwd=TESTS, timeout=600)
    tail = run.stdout[-3000:] + run.stderr[-2000:]
    assert run.returncode == 0, tail
    summary = run.stdout.strip().splitlines()[-1]
    assert re.search(r"\d+ passed", summary) and not re.search(r"skipped|failed|error",
                                                               summary), summary
