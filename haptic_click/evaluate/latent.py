"""Latent paths of a learned representation, their 2-D projection, probes and predictive bands.

* `latent_paths`: the inferred state of every step of every episode
  (``features``: the filtered posterior mean ``E q(s_t | o_<=t, a_<=t)`` for
  the deep POMDP), one ``[T_i, F]`` array per episode;
* `project`: a t-SNE of all those states together (the paper's Fig. 5),
  split back into paths;
* `step_table`, `fit_probe` and `probe_score`: linear probes from states (or
  raw observations) to the simulator's ground truth, fit on some episodes and
  scored on others;
* `predict_with_uncertainty`: ``h``-step predictive mean and std of the
  observations, by sampling the learned transition and observation noise.

No plotting here (the figures are in ``haptic_click.widgets``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from ..data.dataset import HapticDataset
from ..models import Representation
from ..models.base import future_actions
from ..models.latent_gaussian import LatentGaussianModel


def latent_paths(
    model: Representation, dataset: HapticDataset, batch_size: int = 64, sample: bool = False, seed: int = 0
) -> list[np.ndarray]:
    """The per-step states of every episode, cut to its length.

    Args:
        model: any ``Representation`` (``features`` is causal: row ``t``
            summarises ``o_<=t, a_<=t``).
        dataset: the episodes.
        batch_size: episodes per forward pass.
        sample: draw a state from the posterior instead of its mean.
        seed: seed of those draws.

    Returns:
        ``N`` float32 arrays ``[T_i, F]``, in dataset order.
    """
    generator = torch.Generator().manual_seed(int(seed))
    out: list[np.ndarray] = []
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            for start in range(0, len(dataset), batch_size):
                idx = np.arange(start, min(start + batch_size, len(dataset)))
                batch = dataset.to_batch(idx)
                feat = model.features(batch["obs"], batch["actions"], sample=sample, generator=generator)
                feat = feat.float().numpy()
                out += [feat[j, : int(n)].copy() for j, n in enumerate(batch["lengths"])]
    finally:
        model.train(was_training)
    return out


def project(
    paths: Sequence[np.ndarray],
    seed: int = 0,
    perplexity: float = 30.0,
    max_iter: int = 1000,
    pca_dims: int | None = 50,
    threads: int | None = 1,
) -> list[np.ndarray]:
    """t-SNE of every state of every path together, split back into 2-D paths.

    Args:
        paths: ``N`` arrays ``[T_i, F]`` (e.g. from `latent_paths`).
        seed: the embedding's random state.
        perplexity: t-SNE perplexity (lowered automatically for few points).
        max_iter: optimisation iterations.
        pca_dims: reduce to this many dims with PCA first when ``F`` is larger
            (None: never).
        threads: OpenMP threads of the t-SNE gradient, limited only inside
            this call (None: scikit-learn's default, all cores). One thread
            is the default: on a shared or busy machine, more threads can
            be many times slower.

    Returns:
        ``N`` float64 arrays ``[T_i, 2]``.
    """
    from sklearn.decomposition import PCA
    from sklearn.manifold import TSNE
    from threadpoolctl import threadpool_limits

    lengths = [len(p) for p in paths]
    if not lengths or min(lengths) < 1:
        raise ValueError("project needs at least one non-empty path")
    x = np.concatenate([np.asarray(p, np.float64).reshape(len(p), -1) for p in paths])
    if pca_dims is not None and x.shape[1] > pca_dims and x.shape[0] > pca_dims:
        x = PCA(pca_dims, random_state=seed).fit_transform(x)
    n = x.shape[0]
    if n < 5:
        raise ValueError(f"project needs at least 5 states, got {n}")
    tsne = TSNE(2, perplexity=min(perplexity, (n - 1) / 3.0), init="pca", random_state=seed, max_iter=max_iter)
    with threadpool_limits(limits=threads):
        y = tsne.fit_transform(x)
    return np.split(y, np.cumsum(lengths)[:-1])


def clicked_state(dataset: HapticDataset) -> np.ndarray:
    """bool ``[N, T]``: the click has happened by step ``t`` (``t >= truth["click_step"] >= 0``)."""
    if "click_step" not in dataset.truth:
        raise ValueError("the dataset has no truth['click_step']")
    cs = np.asarray(dataset.truth["click_step"])[:, None]
    return (cs >= 0) & (np.arange(dataset.padded_length)[None, :] >= cs)


def near_click(dataset: HapticDataset, radius: int = 3) -> np.ndarray:
    """bool ``[N, T]``: steps within ``radius`` of the episode's click (none if it never clicks)."""
    cs = np.asarray(dataset.truth["click_step"])[:, None]
    return (cs >= 0) & (np.abs(np.arange(dataset.padded_length)[None, :] - cs) <= radius) & dataset.mask


def step_table(
    features: Sequence[np.ndarray] | np.ndarray, dataset: HapticDataset, targets: dict[str, np.ndarray]
) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """Stack the valid steps of every episode into rows for a probe.

    Args:
        features: ``N`` arrays ``[T_i, F]`` (paths), or padded ``[N, T, F]``
            (e.g. ``dataset.obs`` for a raw-observation baseline).
        dataset: the episodes (for the lengths).
        targets: name -> per-step ``[N, T]`` arrays (e.g. ``dataset.truth["knob_angle"]``).

    Returns:
        ``(X [M, F], {name: [M]}, episode [M])`` with ``M`` = the number of valid steps.
    """
    lengths = dataset.lengths
    feats = [np.asarray(features[i])[: int(n)] for i, n in enumerate(lengths)]
    x = np.concatenate(feats).reshape(int(lengths.sum()), -1)
    ys = {k: np.concatenate([np.asarray(v[i])[: int(n)] for i, n in enumerate(lengths)]) for k, v in targets.items()}
    episode = np.repeat(np.arange(len(lengths)), lengths)
    return x, ys, episode


def fit_probe(x: np.ndarray, y: np.ndarray, kind: str = "regression", alpha: float = 1.0, seed: int = 0):
    """Fit a linear probe: standardised ``Ridge`` (regression) or ``LogisticRegression`` (classification).

    Args:
        x: ``[M, F]`` features.
        y: ``[M]`` targets.
        kind: ``"regression"`` or ``"classification"``.
        alpha: ridge penalty (regression) or inverse ``C`` (classification).
        seed: random state of the solver.

    Returns:
        The fitted scikit-learn pipeline; its ``score`` is R² (regression)
        or accuracy (classification).
    """
    from sklearn.linear_model import LogisticRegression, Ridge
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    if kind == "regression":
        est = Ridge(alpha=alpha)
    elif kind == "classification":
        # two classes: Newton steps on the exact Hessian reach lbfgs' optimum in about 10
        # iterations where lbfgs needs hundreds on nearly separable states (the LSTM's
        # 256 features of the speaker: 9 against 536, 0.4 against 10 s of CPU, the same accuracy)
        solver = "newton-cholesky" if len(np.unique(y)) == 2 else "lbfgs"
        est = LogisticRegression(C=1.0 / alpha, max_iter=2000, random_state=seed, solver=solver)
    else:
        raise ValueError(f"kind must be 'regression' or 'classification', got {kind!r}")
    return make_pipeline(StandardScaler(), est).fit(x, y)


def probe_score(
    x_train: np.ndarray,
    y_train: np.ndarray,
    x_test: np.ndarray,
    y_test: np.ndarray,
    kind: str = "regression",
    alpha: float = 1.0,
    seed: int = 0,
) -> float:
    """Fit a linear probe (`fit_probe`) on some rows and score it on others.

    Returns:
        R² (regression) or accuracy (classification) on the test rows; NaN if there are none.
    """
    model = fit_probe(x_train, y_train, kind, alpha, seed)
    return float(model.score(x_test, y_test)) if len(y_test) else float("nan")


def predict_with_uncertainty(
    model: Any, obs, actions, horizon: int = 1, n_samples: int = 32, seed: int = 0
) -> tuple[np.ndarray, np.ndarray | None]:
    """``h``-step predictive mean and std of ``o_{t+h}`` for every ``t`` of a batch.

    For the deep POMDP: draw ``s_t`` from ``q``, roll the learned transition
    ``p(s_{t+1} | s_t, a_{t+1})`` forward with the recorded actions by
    sampling, decode ``g_mu`` and add the observation noise ``g_sigma²``; the
    mean and std are over ``n_samples`` such rollouts. For a model without
    these parts (the baselines) the std is None and the mean is its
    ``predict``.

    Args:
        model: a ``Representation``.
        obs: ``[B, T, D]``.
        actions: ``[B, T]``.
        horizon: steps ahead ``h >= 1``.
        n_samples: rollouts per starting step.
        seed: seed of the rollouts.

    Returns:
        ``(mean [B, T, D], std [B, T, D] or None)``; entry ``[:, t]`` predicts ``o_{t+h}``.
    """
    h = int(horizon)
    obs = torch.as_tensor(np.asarray(obs), dtype=torch.float32)
    actions = torch.as_tensor(np.asarray(actions), dtype=torch.int64)
    with torch.no_grad():
        if not isinstance(model, LatentGaussianModel):
            return model.predict(obs, actions, (h,))[h].numpy(), None
        g = torch.Generator().manual_seed(int(seed))
        mean, std = model.encode(obs, actions)
        b, t, s = mean.shape
        ahead = future_actions(actions, h).reshape(b * t, h).repeat(n_samples, 1)
        z = (mean + std * torch.randn(n_samples, b, t, s, generator=g)).reshape(-1, s)
        delta = model.observation_mode == "delta"
        frame = obs.reshape(1, b * t, -1).expand(n_samples, -1, -1).reshape(n_samples * b * t, -1)
        for k in range(h):
            z = model.step(z, ahead[:, k], sample=True, generator=g)
            if delta:  # the decoder gives the change of the frame: accumulate sampled changes
                o_mean, o_std = model.observation(z)
                frame = frame + o_mean + o_std * torch.randn(o_mean.shape, generator=g)
        if delta:
            draws = frame
        else:
            o_mean, o_std = model.observation(z)
            draws = o_mean + o_std * torch.randn(o_mean.shape, generator=g)
        draws = draws.reshape(n_samples, b, t, -1)
    return draws.mean(0).numpy(), draws.std(0).numpy()


def clicked_probe(model: Any, train: HapticDataset, test: HapticDataset, seed: int = 0) -> float:
    """Accuracy of a linear probe of "clicked yet" on rotating frames, from a representation's state.

    The probe (standardised logistic regression) is fitted on the rotating
    frames of `train` and scored on those of `test`; the labels come from the
    simulator's `truth["click_step"]`, used here to evaluate only. A state
    that keeps the click scores near 1; the base rate is the share of
    rotating frames after the click.

    Args:
        model: any `Representation` (its posterior-mean `features`); a
            `LastFramePredictor` probes the raw frame.
        train: episodes to fit the probe on.
        test: held-out episodes to score it on.
        seed: random state of the solver.

    Returns:
        accuracy in [0, 1] (NaN without rotating test frames).
    """
    rows = []
    for data in (train, test):
        with torch.no_grad():
            feats = model.features(torch.as_tensor(data.obs), torch.as_tensor(data.actions)).numpy()
        x, ys, _ = step_table(feats, data, {"clicked": clicked_state(data), "rotating": np.asarray(data.actions) == 1})
        keep = ys["rotating"].astype(bool)
        rows.append((x[keep], ys["clicked"][keep].astype(int)))
    (x_tr, y_tr), (x_te, y_te) = rows
    if len(np.unique(y_tr)) < 2:
        raise ValueError("clicked_probe: the training frames are all on one side of the click")
    return probe_score(x_tr, y_tr, x_te, y_te, kind="classification", seed=seed)
