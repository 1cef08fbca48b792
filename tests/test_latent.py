"""What a latent state knows: `haptic_click.evaluate.latent`'s tables and probes on states with a known answer.

A representation whose state *is* the label must be probed perfectly; one whose state is noise
must score the base rate (the share of the majority class) and no more.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stubs import StubRepresentation

from haptic_click.data import HapticDataset
from haptic_click.evaluate import latent

D, A = 4, 3


def clicking_data(n: int = 40, T: int = 30, seed: int = 0, labelled: bool = True) -> HapticDataset:
    """Episodes that hold, rotate (a click at a random rotating step, or none) and stop.

    Channel 0 of the frames is the "clicked yet" label when `labelled` (else noise); the others are noise.
    """
    rng = np.random.default_rng(seed)
    lengths = rng.integers(T // 2, T + 1, n)
    actions = np.zeros((n, T), np.int64)
    click = np.full(n, -1)
    for i, L in enumerate(lengths):
        actions[i, 3 : L - 2], actions[i, L - 2 : L] = 1, 2
        if rng.random() < 0.8:
            click[i] = rng.integers(4, L - 3)
    clicked = (click[:, None] >= 0) & (np.arange(T)[None] >= click[:, None])
    mask = np.arange(T)[None] < lengths[:, None]
    obs = rng.normal(size=(n, T, D)).astype(np.float32)
    if labelled:
        obs[..., 0] = clicked
    obs *= mask[..., None]
    return HapticDataset(
        obs, actions * mask, np.zeros((n, T)), lengths, click >= 0, {"click_step": click}, {"knob": "fan"}, n_actions=A
    )


class FrameState(StubRepresentation):
    """The state is the current frame itself (channels `keep`): what the probe sees is exactly the frame."""

    def __init__(self, keep):
        super().__init__()
        self.obs_dim, self.n_actions, self.keep = D, A, list(keep)
        self.feature_dim = len(self.keep)

    def features(self, obs, actions, sample=False, generator=None):
        return torch.as_tensor(obs)[..., self.keep]


def rotating_base_rate(data: HapticDataset) -> float:
    rotating = (data.actions == 1) & data.mask
    p = latent.clicked_state(data)[rotating].mean()
    return max(p, 1 - p)


def test_a_state_that_is_the_label_is_probed_perfectly():
    train, test = clicking_data(seed=0), clicking_data(seed=1)
    assert latent.clicked_probe(FrameState([0]), train, test) == 1.0


def test_a_state_of_noise_scores_no_better_than_the_base_rate():
    train, test = clicking_data(n=120, seed=0, labelled=False), clicking_data(n=120, seed=1, labelled=False)
    acc = latent.clicked_probe(FrameState([1, 2, 3]), train, test)
    base = rotating_base_rate(test)
    assert 0.5 < base < 0.9  # the test is only informative when both classes are common
    assert base - 0.1 < acc <= base + 0.02, (acc, base)  # a noise fit may lose a little, never gain


def test_clicked_state_starts_at_the_click_and_never_without_one():
    data = clicking_data(n=6, seed=3)
    state = latent.clicked_state(data)
    for i, c in enumerate(data.truth["click_step"]):
        want = np.zeros(data.padded_length, bool) if c < 0 else np.arange(data.padded_length) >= c
        np.testing.assert_array_equal(state[i], want)


def test_step_table_keeps_the_valid_steps_only_in_episode_order():
    data = clicking_data(n=5, seed=4)
    x, ys, episode = latent.step_table(data.obs, data, {"phase": data.actions})
    assert len(x) == len(episode) == data.lengths.sum()
    np.testing.assert_array_equal(episode, np.repeat(np.arange(5), data.lengths))
    np.testing.assert_array_equal(x, data.obs[data.mask])
    np.testing.assert_array_equal(ys["phase"], data.actions[data.mask])


def test_near_click_is_a_window_on_valid_steps():
    data = clicking_data(n=8, seed=5)
    near = latent.near_click(data, radius=2)
    for i, c in enumerate(data.truth["click_step"]):
        got = np.flatnonzero(near[i])
        want = [] if c < 0 else [t for t in range(c - 2, c + 3) if 0 <= t < data.lengths[i]]
        np.testing.assert_array_equal(got, want)


def test_a_regression_probe_recovers_a_linear_target_and_not_noise():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, 3))
    y = x @ np.array([1.0, -2.0, 0.5])
    assert latent.probe_score(x[:300], y[:300], x[300:], y[300:]) > 0.99
    noise = rng.normal(size=400)
    assert latent.probe_score(x[:300], noise[:300], x[300:], noise[300:]) < 0.05


def test_the_two_class_probe_reaches_the_optimum_lbfgs_reaches():
    """Newton steps (the two-class solver) and lbfgs minimise the same convex loss: the same weights."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.preprocessing import StandardScaler

    rng = np.random.default_rng(1)
    x = rng.normal(size=(600, 40))
    y = (x[:, :3].sum(1) + 0.5 * rng.normal(size=600) > 0).astype(int)  # nearly separable
    fitted = latent.fit_probe(x, y, "classification")
    est = fitted[-1]
    assert est.solver == "newton-cholesky"
    ref = LogisticRegression(max_iter=20000, tol=1e-10).fit(StandardScaler().fit_transform(x), y)
    np.testing.assert_allclose(est.coef_, ref.coef_, rtol=1e-3, atol=1e-3)
    three = latent.fit_probe(x, np.digitize(x[:, 0], [-0.5, 0.5]), "classification")
    assert three[-1].solver == "lbfgs"  # more classes: the default solver


def test_the_probe_refuses_training_frames_on_one_side_of_the_click():
    data = clicking_data(seed=6)
    data.truth["click_step"][:] = -1  # nothing ever clicks
    with pytest.raises(ValueError, match="one side of the click"):
        latent.clicked_probe(FrameState([0]), data, clicking_data(seed=7))


def test_unknown_probe_kinds_are_refused():
    with pytest.raises(ValueError, match="kind"):
        latent.fit_probe(np.zeros((4, 1)), np.zeros(4), kind="ranking")
