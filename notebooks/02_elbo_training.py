# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 02 · The deep variational POMDP, trained on the ELBO
#
# **What this notebook teaches.** The paper's model of haptic sequences
# (§III): its parts and the probability factor each computes, the evidence
# lower bound (ELBO) it is trained on, what the ELBO's terms do during
# training, how well the model predicts the next frames (with uncertainty),
# and how it compares with the paper's baselines (and a persistence forecast)
# on multi-step prediction (Table I, left).
#
# **What it needs.** Notebook 01 (the data format and the time convention)
# and the standard dataset `knobs-v2` (stirrer). It trains four models on the
# CPU: about 3 minutes in total with the full budget; with the environment
# variable `CI` set (the tests) two epochs on a few sequences.

# %%
import os
import tempfile

import numpy as np
import torch

import haptic_click as hc
from haptic_click import latent
from haptic_click.evaluate import prediction_error
from haptic_click.models import ChancePredictor, HapticPOMDP, LastFramePredictor, LSTMPredictor, NonRecurrent
from haptic_click.learn.train import ELBOConfig, load_checkpoint, save_checkpoint, train_elbo
from haptic_click.widgets import figures

SMOKE = "CI" in os.environ  # tests and CI: tiny budgets
torch.set_num_threads(1)  # these models are small: one thread is as fast, and much faster on a busy machine
figures.setup_notebook_plotly()  # plotly.js embedded once here: figures render offline

# %% [markdown]
# ## 1. The model and its factors
#
# A latent state $s_t \in \mathbb{R}^S$ explains everything the robot feels.
# With actions (phases) $a_t$, observations $o_t \in [-1, 1]^{44}$ and expert
# labels $r_t \in \{-1, 0, +1\}$, the generative model is
#
# $$p(o_{1:T}, r_{1:T}, s_{1:T} \mid a_{1:T}) = p(s_1) \prod_{t=2}^{T} p(s_t \mid s_{t-1}, a_t)
#   \prod_{t=1}^{T} p(o_t \mid s_t)\, p(r_t \mid s_t)$$
#
# | factor | module | form |
# |---|---|---|
# | prior $p(s_1)$ | — | $\mathcal N(0, I)$ |
# | transition $p(s_t \mid s_{t-1}, a_t)$ | `TransitionModel` | $\mathcal N(f_\mu(s_{t-1}, a_t), \operatorname{diag} f_\sigma^2)$, two-layer MLP |
# | observation $p(o_t \mid s_t)$ | `ObservationModel` | $\mathcal N(g_\mu(s_t), \operatorname{diag} g_\sigma^2)$, two-layer MLP |
# | reward $p(r_t \mid s_t)$ | `RewardModel` | categorical over the 3 labels (the paper used a Gaussian; `reward_head="gaussian"`) |
# | recognition $q(s_t \mid o_{\le t}, a_{\le t})$ | `RecognitionNet` | two LSTMs (observations, actions) merged into a mean and a std |
#
# The recognition network is a causal *filter*: the state at $t$ depends on
# nothing after $t$, so the same network runs online on the robot. Training
# maximises the ELBO, a lower bound on $\log p(o, r \mid a)$:
#
# $$\mathcal L = \sum_t \mathbb E_q\big[\log p(o_t \mid s_t) + \log p(r_t \mid s_t)\big]
#   - \mathrm{KL}\big(q(s_1) \,\|\, p(s_1)\big)
#   - \sum_{t \ge 2} \mathrm{KL}\big(q(s_t) \,\|\, p(s_t \mid s_{t-1}^{(l)}, a_t)\big)$$
#
# with $s_{t-1}^{(l)} = \mu_{t-1} + \sigma_{t-1} \odot \varepsilon$ one
# reparameterised sample. Every KL is between Gaussians, so it is analytic;
# since the filter does not depend on the sample, all time steps are computed
# in parallel.

# %%
model = HapticPOMDP(obs_dim=44, n_actions=3, latent_dim=16, hidden_dim=32 if SMOKE else 128, seed=0)
for name, part in [("transition", model.transition), ("observation", model.observation),
                   ("reward", model.reward), ("recognition", model.recognition)]:
    print(f"{name:12s} {sum(p.numel() for p in part.parameters()):7d} parameters  {type(part).__name__}")

# %% [markdown]
# ## 2. Data
#
# The stirrer of `knobs-v2`: 100 successful and 100 failed episodes of the
# chance controller. We hold out 20 % of the episodes (with the same share of
# successes) for validation and every evaluation below.

# %%
data = hc.load_standard("knobs-v2", knob="stirrer")
train, val = data.split(0.2, seed=0)
if SMOKE:
    train, val = train[:24], val[:8]
print(f"train: {len(train)} episodes, val: {len(val)} episodes")

# %% [markdown]
# ## 3. Training
#
# `train_elbo` minimises the negative ELBO per valid step with Adam and stops
# early when the validation loss stops improving (keeping the best epoch).
# Every later-work helper (KL annealing, free nats, a std floor, an
# identity-initialised transition, a multi-step loss, gradient clipping) is
# an option of `ELBOConfig` or of the model, and off here.

# %%
config = ELBOConfig(epochs=2 if SMOKE else 150, patience=10, seed=0)
history = train_elbo(model, train, val, config, progress=not SMOKE)
print(f"{len(history['epoch'])} epochs in {sum(history['time_s']):.0f} s, best epoch {history['best_epoch']}")
figures.elbo_figure(history).show()

# %% [markdown]
# Reading the curves: the observation log-likelihood climbs as the model
# learns to explain the frames; the KL term is the price, in nats, of the
# information the states carry beyond what the transition model predicts.
# The reward term is small in nats, but it is the one that ties the states to
# the task's labels, which Q-learning builds on (notebooks 03 and 04).
#
# ## 4. Predictions against the recording, with uncertainty
#
# From the filtered state at $t$, the model rolls its transition forward with
# the recorded actions and decodes the frames it expects. Sampling the
# transition and the observation noise gives a predictive mean and std
# (`latent.predict_with_uncertainty`); the band is ±2σ.

# %%
i = int(np.flatnonzero(val.success & (val.truth["click_step"] >= 0))[0])
n = int(val.lengths[i])
batch = val.to_batch([i])
for h in (1, 5):
    mean, std = latent.predict_with_uncertainty(model, batch["obs"], batch["actions"], horizon=h,
                                                n_samples=32, seed=0)
    figures.prediction_figure(val.obs[i, :n], mean[0, :n], std[0, :n], horizon=h, phase=val.actions[i, :n],
                              title=f"{h}-step predictions, validation episode {i} (click at step "
                                    f"{val.truth['click_step'][i]}; band ±2σ)").show()

# %% [markdown]
# ## 5. Multi-step prediction against the baselines (Table I, left)
#
# The paper's baselines, behind the same `Representation` interface:
#
# * **chance**: predicts a frame drawn at random from the training set;
# * **non-recurrent**: an Embed-to-Control-style encoder over the last 5
#   frames, with its own latent transition;
# * **LSTM**: a DeepMPC-style recurrent network over $(o_t, a_t)$ that
#   predicts $o_{t+1}$ and feeds its own predictions back for longer horizons.
#
# and one of ours, not the paper's: **last frame**, the persistence forecast
# $\hat o_{t+h} = o_t$ (`LastFramePredictor`, nothing to train). A model
# that does not beat it has learned nothing about how the frames change.
#
# The error is the L2 norm over the 44 values of the mean prediction of
# $o_{t+h}$, over every step $t$ of every validation episode.

# %%
baselines = {
    "chance": (ChancePredictor(44, 3, seed=0), 1),
    "non_recurrent": (NonRecurrent(44, 3, hidden_dim=32 if SMOKE else 128, seed=0), 2 if SMOKE else 60),
    "lstm": (LSTMPredictor(44, 3, hidden_dim=16 if SMOKE else 64, seed=0), 2 if SMOKE else 100),
    "last_frame": (LastFramePredictor(44, 3), 1),
}
results = {"ours": prediction_error(model, val, horizons=(1, 5, 10))}
for name, (m, epochs) in baselines.items():
    h = train_elbo(m, train, val, ELBOConfig(epochs=epochs, patience=10, seed=0), progress=False)
    results[name] = prediction_error(m, val, horizons=(1, 5, 10))
    trained = (f"trained {len(h['epoch'])} epochs in {sum(h['time_s']):.0f} s" if h["epoch"] else
               "stores the training frames" if name == "chance" else "nothing to train")
    print(f"{name:14s} {trained}")
figures.prediction_error_table(results).show()
figures.prediction_error_bars(results).show()

# %%
for h in (1, 5, 10):
    best = min(results, key=lambda name: results[name][h][0])
    print(f"t+{h}: lowest error {results[best][h][0]:.3f} ({best})")

# %% [markdown]
# The numbers above come from this run (a few minutes of CPU, one seed):
# treat small differences with care, the std columns show how much the error
# varies from step to step. The full comparison over the three knobs, with
# full training budgets, is `haptic-click reproduce` (notebook 05).
#
# How low could the error go? The simulator's physics is deterministic once an
# episode is drawn, and only the sensor adds noise afterwards; a forecaster
# handed the simulator's whole state (which no model here may read) errs by
# about 0.16 at 1, 5 and 10 steps alike on every knob, against persistence's
# 0.27 / 0.46 / 0.69 on the stirrer (`python bench/forecast_ceiling.py`, which
# copies the simulator at every step and averages its continuations). So the
# growth of every error above with the horizon is not noise: it is what the
# frames so far do not tell of the knob's state — where its click is, how fast
# the wrist turns — which is the partial observability this package is about.
#
# ## 6. Saving and loading
#
# A checkpoint carries the weights, the constructor config, the dimensions
# and a schema version; `load_checkpoint` rebuilds the model and refuses a
# file of another class or configuration.

# %%
with tempfile.TemporaryDirectory() as tmp:
    path = save_checkpoint(model, os.path.join(tmp, "ours_stirrer.pt"), extra={"history": history})
    again = load_checkpoint(path, expect_class=HapticPOMDP)
    print(again.config)
    print("same predictions:", np.allclose(prediction_error(again, val)[1], results["ours"][1]))
