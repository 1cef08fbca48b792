"""`KnobVectorEnv` against Gymnasium's own vector env of `KnobEnv`s and against independent `KnobEnv`s."""

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from haptic_click.sim import ENV_IDS, KnobEnv, KnobVectorEnv


def actions(rng: np.random.Generator, t: int, n: int) -> np.ndarray:
    """Hold, then mostly rotate with early and late stops: slips, clicks, walls and timeouts happen."""
    a = np.where(rng.random(n) < 0.93, 1, 2) if t % 45 > 4 else np.zeros(n, np.int64)
    return a.astype(np.int64)


@pytest.mark.parametrize("env_id", sorted(ENV_IDS.values()))
def test_make_vec_matches_gymnasiums_sync_vector_env(env_id):
    n = 6
    ours = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    ref = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="sync")
    assert isinstance(ours.unwrapped, KnobVectorEnv)
    assert ours.metadata["autoreset_mode"] == ref.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert ours.observation_space == ref.observation_space and ours.action_space == ref.action_space
    o1, _ = ours.reset(seed=11)
    o2, _ = ref.reset(seed=11)
    np.testing.assert_array_equal(o1, o2)
    rng, ends = np.random.default_rng(0), 0
    for t in range(260):
        a = actions(rng, t, n)
        got, want = ours.step(a), ref.step(a)
        for x, y in zip(got[:4], want[:4]):
            np.testing.assert_array_equal(x, y)
        assert ours.observation_space.contains(got[0])
        ends += int((got[2] | got[3]).sum())
    assert ends >= 2 * n  # every sub-environment went through autoresets


def test_sub_environments_are_independent_knob_envs():
    n, seed = 4, 3
    vec = KnobVectorEnv(n, knob="fan", max_steps=40)
    envs = [KnobEnv("fan", max_steps=40) for _ in range(n)]
    obs, _ = vec.reset(seed=seed)
    for i, env in enumerate(envs):
        np.testing.assert_array_equal(obs[i], env.reset(seed=seed + i)[0])
    ended = np.zeros(n, bool)
    rng = np.random.default_rng(1)
    for t in range(150):
        a = actions(rng, t, n)
        obs, rew, term, trunc, info = vec.step(a)
        for i, env in enumerate(envs):
            if ended[i]:  # next-step autoreset: the action is ignored
                o, r, te, tr = env.reset()[0], 0.0, False, False
            else:
                o, r, te, tr, _ = env.step(int(a[i]))
            np.testing.assert_array_equal(obs[i], o)
            assert (rew[i], term[i], trunc[i]) == (r, te, tr)
        ended = term | trunc
    assert set(info) >= {"success", "_success", "t", "_t"}


def test_reset_seeds_list_and_none():
    vec = KnobVectorEnv(3, knob="speaker")
    a, _ = vec.reset(seed=[5, None, 7])
    b, _ = KnobVectorEnv(3, knob="speaker").reset(seed=[5, 9, 7])
    np.testing.assert_array_equal(a[[0, 2]], b[[0, 2]])
    c, _ = vec.reset()  # the generators carry on: new episodes
    assert not np.array_equal(a, c)
    with pytest.raises(ValueError, match="list of 3 seeds"):
        vec.reset(seed=[1, 2])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"num_envs": 0}, "num_envs must be an integer >= 1, got 0"),
        ({"num_envs": 2.5}, "num_envs must be an integer >= 1, got 2.5"),
        ({"num_envs": True}, "num_envs must be an integer >= 1, got True"),
        ({"num_envs": 2, "max_steps": 0}, "max_steps must be an integer >= 1, got 0"),
        ({"num_envs": 2, "kernel": "gpu"}, "kernel must be 'numba' or 'numpy', got 'gpu'"),
        ({"num_envs": 2, "knob": "toaster"}, "toaster"),
    ],
)
def test_constructor_arguments_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        KnobVectorEnv(**kwargs)


def test_step_before_reset_and_bad_actions_raise():
    vec = KnobVectorEnv(2)
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros(2, np.int64))
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(2,\)"):
        vec.step(np.zeros(3, np.int64))
    with pytest.raises(ValueError, match="actions must be"):
        vec.step(np.array([0, 5]))
