"""Gymnasium API conformance of cdacn.make: spaces, dtypes and shapes, observations inside
their space, the step tuple's types, seeding, options, rendering and the order rules."""
import importlib
import math
import warnings

import numpy as np
import pytest

import cdacn

NAMES = [e["name"] for e in cdacn.envs()]
OBSERVATIONS = ["state", "pixels"]


def test_every_registered_env_is_listed_with_its_settings():
    assert NAMES == ["acrobot", "acrobot-gymnasium", "bounce", "pendulum"]
    acrobot = cdacn.envs()[0]
    assert acrobot["description"].startswith("the thesis's acrobot")
    assert any(line.startswith("dt = 0.05") for line in acrobot["settings"])


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("observation", OBSERVATIONS)
def test_spaces_and_step_types(name, observation):
    env = cdacn.make(name, observation=observation)
    spec = cdacn._envs.spec(name, [])
    if observation == "pixels":
        assert env.observation_space.shape == (4, 84, 84)
        assert env.observation_space.dtype == np.uint8
        assert np.all(env.observation_space.low == 0) and np.all(env.observation_space.high == 255)
    else:
        d = len(spec["observation_names"])
        assert env.observation_space.shape == (d,)
        assert env.observation_space.dtype == np.float32
        np.testing.assert_array_equal(env.observation_space.low,
                                      np.float32(spec["observation_low"]))
        np.testing.assert_array_equal(env.observation_space.high,
                                      np.float32(spec["observation_high"]))
    assert env.action_space.shape == (spec["action_dim"],)
    assert env.action_space.dtype == np.float32
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)

    obs, info = env.reset(seed=1)
    assert isinstance(obs, np.ndarray) and obs.dtype == env.observation_space.dtype
    assert obs.shape == env.observation_space.shape
    assert env.observation_space.contains(obs)
    assert info == {}
    env.action_space.seed(2)
    for _ in range(30):
        out = env.step(env.action_space.sample())
        assert len(out) == 5
        obs, reward, terminated, truncated, info = out
        assert type(reward) is float and math.isfinite(reward)
        assert type(terminated) is bool and type(truncated) is bool
        assert isinstance(info, dict)
        assert env.observation_space.contains(obs), obs
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()


def test_metadata_spec_and_render_fps():
    env = cdacn.make("acrobot")
    assert env.metadata["render_modes"] == ["rgb_array"]
    assert env.metadata["render_fps"] == pytest.approx(20.0)  # dt = 0.05
    assert env.spec.id == "cdacn/Acrobot-v0"
    assert env.spec.entry_point == "cdacn:make"
    assert env.spec.kwargs["name"] == "acrobot"
    assert env.max_episode_steps == 500
    assert env.unwrapped is env


def test_settings_are_keywords_of_make():
    env = cdacn.make("acrobot", dt=0.1, dynamics="nips", max_episode_steps=3, torque_scale=2)
    assert env.config["dt"] == 0.1
    assert env.config["dynamics"] == "nips"
    assert env.config["torque_scale"] == 2
    env.reset(seed=0)
    flags = [env.step(np.zeros(1))[3] for _ in range(3)]
    assert flags == [False, False, True]  # the time limit of 3 steps truncates


def test_same_seed_same_episode_and_reset_without_seed_continues():
    def episode(env, seed):
        obs, _ = env.reset(seed=seed)
        seq = [obs]
        for t in range(40):
            seq.append(env.step(np.array([math.sin(t)]))[0])
        return np.stack(seq)

    a, b = cdacn.make("bounce"), cdacn.make("bounce")
    np.testing.assert_array_equal(episode(a, 7), episode(b, 7))
    # reset() without a seed continues the stream: the same in both, and not the seeded start.
    next_a, next_b = a.reset()[0], b.reset()[0]
    np.testing.assert_array_equal(next_a, next_b)
    assert not np.array_equal(next_a, a.reset(seed=7)[0])
    assert not np.array_equal(episode(a, 7), episode(b, 8))


def test_first_reset_without_seed_draws_from_entropy():
    starts = {cdacn.make("acrobot").reset()[0].tobytes() for _ in range(5)}
    assert len(starts) == 5


def test_bad_seeds_are_value_errors():
    env = cdacn.make("acrobot")
    for seed in (-1, 2**64, 1.5, "3", True, np.arange(4), np.array([1.5])):
        with pytest.raises(ValueError, match="seed must be None or an integer"):
            env.reset(seed=seed)
    env.reset(seed=2**64 - 1)
    env.reset(seed=np.int64(5))


def test_huge_integer_arguments_are_value_errors():
    """Beyond a C int pybind11 gave a TypeError with its signature dump; now one line."""
    for kwargs in ({"frames": 10**20}, {"frames": -10**20}):
        with pytest.raises(ValueError, match=r"frames = -?1(0)+ is out of range"):
            cdacn.make("acrobot", observation="pixels", **kwargs)
    for kwargs in ({"threads": 10**20}, {"frames": 10**20}, {"num_envs": 10**20}):
        key = next(iter(kwargs))
        with pytest.raises(ValueError, match=f"{key} = 1(0)+ is out of range"):
            cdacn.vector.make("acrobot", **({"num_envs": 2} | kwargs))


def test_a_state_that_overflows_the_physics_is_an_error_not_nan():
    """A huge state set by hand overflows acrobot's arithmetic: step() says so (as cdacn
    rollout does) instead of returning NaN; a reset goes on as usual."""
    env = cdacn.make("acrobot")
    env.reset(seed=0, options={"state": [1e308] * 4})
    with pytest.raises(ValueError, match=r"step\(\): the state .*became non-finite .*"
                                         r"arithmetic overflowed"):
        env.step(np.zeros(1))
    obs, _ = env.reset(seed=0)
    assert np.all(np.isfinite(env.step(np.zeros(1))[0]))


def test_options_state_sets_the_physical_state():
    env = cdacn.make("acrobot")
    obs, _ = env.reset(seed=0, options={"state": [math.pi, 0.0, 0.0, 0.0]})
    assert obs[0] == pytest.approx(-1.0) and obs[1] == pytest.approx(0.0, abs=1e-7)
    np.testing.assert_allclose(env.physical_state, [math.pi, 0, 0, 0])
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"velocity": 1})
    with pytest.raises(ValueError):
        env.reset(options={"state": [0.0, 0.0]})  # wrong length: the env's own message
    px = cdacn.make("acrobot", observation="pixels")
    upright, _ = px.reset(seed=0, options={"state": [math.pi, 0.0, 0.0, 0.0]})
    hanging, _ = px.reset(seed=0)
    assert not np.array_equal(upright, hanging)
    assert all(np.array_equal(upright[0], upright[i]) for i in range(4))  # refilled stack


def test_pixel_stack_holds_the_last_frames():
    env = cdacn.make("bounce", observation="pixels", frames=2)
    assert env.observation_space.shape == (2, 84, 84)
    obs, _ = env.reset(seed=3)
    assert np.array_equal(obs[0], obs[1])  # every slot holds the first frame at reset
    prev = obs
    for _ in range(5):
        obs = env.step(np.array([1.0]))[0]
        assert np.array_equal(obs[0], prev[1])  # the stack shifted by one frame
        prev = obs


def test_render_rgb_array_and_without_mode():
    env = cdacn.make("bounce", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (336, 336, 3) and frame.dtype == np.uint8
    assert frame.max() > 0
    plain = cdacn.make("bounce")
    plain.reset(seed=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert plain.render() is None
    assert any("render_mode" in str(w.message) for w in caught)
    with pytest.raises(ValueError, match="render_mode"):
        cdacn.make("bounce", render_mode="human")


def test_actions_are_clipped_like_the_cli():
    a, b = cdacn.make("pendulum"), cdacn.make("pendulum")
    a.reset(seed=4)
    b.reset(seed=4)
    np.testing.assert_array_equal(a.step(np.array([7.0]))[0], b.step(np.array([1.0]))[0])


def test_accepted_action_types():
    env = cdacn.make("acrobot")
    env.reset(seed=0)
    for action in ([0.5], (0.5,), np.array([0.5], np.float32), np.array([1], np.int64)):
        env.step(action)


@pytest.mark.parametrize("action, message", [
    (np.zeros(2), r"action has shape \(2,\), expected \(1,\)"),
    (0.5, r"action has shape \(\), expected \(1,\)"),
    (np.zeros((1, 1)), r"shape \(1, 1\)"),
    (np.array(["a"]), "dtype <U1"),
    (np.array([True]), "dtype bool"),
    ([object()], "dtype object"),
    (np.array([1 + 1j]), "dtype complex128"),
    (np.array([np.nan]), "finite|NaN|nan"),
    (np.array([np.inf]), "finite|inf"),
])
def test_bad_actions_are_value_errors(action, message):
    env = cdacn.make("acrobot")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)
    env.step(np.zeros(1))  # the env is still usable


def test_call_order_errors_are_runtime_errors():
    env = cdacn.make("acrobot", max_episode_steps=1)
    with pytest.raises(RuntimeError, match=r"step\(\) before reset\(\)"):
        env.step(np.zeros(1))
    env.reset(seed=0)
    assert env.step(np.zeros(1))[3] is True
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step(np.zeros(1))
    env.reset()
    env.step(np.zeros(1))
    env.close()
    with pytest.raises(RuntimeError, match=r"after close\(\)"):
        env.reset()


def test_gymnasium_termination_is_terminated_not_truncated():
    env = cdacn.make("acrobot-gymnasium")
    # Tip above the bar: the first step terminates with reward 0.
    env.reset(seed=0, options={"state": [math.pi, 0.0, 0.0, 0.0]})
    _, reward, terminated, truncated, _ = env.step(np.zeros(1))
    assert (reward, terminated, truncated) == (0.0, True, False)


@pytest.mark.parametrize("kwargs, message", [
    ({"name": "cartpole"}, "cartpole"),
    ({"name": "acrobot", "no_such_setting": 1}, "no_such_setting"),
    ({"name": "acrobot", "dt": 5.0}, "dt"),
    ({"name": "acrobot", "dt": float("nan")}, "dt"),
    ({"name": "acrobot", "dynamics": "fast"}, "dynamics"),
    ({"name": "acrobot", "dt": [1]}, "a setting is a number"),
    ({"name": "acrobot", "observation": "rgb"}, "observation must be 'state' or 'pixels'"),
    ({"name": "acrobot", "observation": "pixels", "frames": 0}, "frames"),
    ({"name": "acrobot", "frames": 2.5}, "frames must be an integer"),
])
def test_bad_make_arguments_are_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        cdacn.make(**kwargs)


def test_setting_errors_carry_the_cli_message(cdacn_binary):
    import subprocess
    cli = subprocess.run([str(cdacn_binary), "check", "--env", "acrobot", "--set", "dt=5",
                          "--steps", "1"], capture_output=True, text=True)
    assert cli.returncode != 0
    with pytest.raises(ValueError) as caught:
        cdacn.make("acrobot", dt=5)
    assert str(caught.value) in cli.stderr


def test_gymnasium_entry_point_builds_each_env():
    # What gymnasium.make("cdacn/...") calls: the entry point with the registered kwargs.
    module, attr = "cdacn:make".split(":")
    entry = getattr(importlib.import_module(module), attr)
    for name in NAMES:
        assert name in cdacn.GYMNASIUM_IDS
        env = entry(name=name, observation="state")
        assert env.spec.id == cdacn.GYMNASIUM_IDS[name]
