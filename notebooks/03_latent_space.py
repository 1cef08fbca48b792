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
# # 03 · The latent space: paths of success and failure
#
# **What this notebook teaches.** What the deep POMDP's inferred states
# $\mathbb E\,q(s_t \mid o_{\le t}, a_{\le t})$ look like: a t-SNE projection
# of the paths of successful (blue) and failed (red) episodes, with the frames
# the expert labels marked, for each knob (the paper's Fig. 5); then a
# quantitative check with *linear probes*: how well a linear map from the
# state recovers the simulator's ground truth (the knob angle, and whether
# the click has happened yet), on episodes neither the model nor the probe saw,
# against probes on the raw observation. Last, an app to explore the paths
# step by step: the state, the frame, the model's prediction and the probe together.
#
# **What it needs.** Notebook 02 (the model and its training). It trains one
# model per knob with a short budget (a few minutes on a CPU in total; with
# the environment variable `CI` set, the tests, two epochs on a few episodes).

# %%
import os

import numpy as np
import torch

import haptic_click as hc
from haptic_click import latent
from haptic_click.models import HapticPOMDP
from haptic_click.learn.train import ELBOConfig, train_elbo
from haptic_click.widgets import figures
from haptic_click.widgets.apps import LatentExplorer

SMOKE = "CI" in os.environ  # tests and CI: tiny budgets
torch.set_num_threads(1)  # small models: one thread is as fast, and much faster on a busy machine
figures.setup_notebook_plotly()  # plotly.js embedded once here: figures render offline
KNOBS = list(hc.sim.KNOBS)

# %% [markdown]
# ## 1. One model per knob
#
# As in notebook 02: 80 % of the episodes train the model, the other 20 %
# (with the same share of successes) are held out for everything below.

# %%
models, splits = {}, {}
for knob in KNOBS:
    data = hc.load_standard("knobs-v2", knob=knob)
    train, val = data.split(0.2, seed=0)
    if SMOKE:
        train, val = train[:24], val[:12]
    model = HapticPOMDP(44, 3, latent_dim=16, hidden_dim=32 if SMOKE else 128, seed=0)
    history = train_elbo(model, train, val, ELBOConfig(epochs=2 if SMOKE else 60, patience=8, seed=0),
                         progress=False)
    models[knob], splits[knob] = model, (train, val)
    print(f"{knob:8s} {len(history['epoch'])} epochs in {sum(history['time_s']):4.0f} s, "
          f"validation ELBO {-history['val']['loss'][-1]:.2f} nats/step")

# %% [markdown]
# ## 2. t-SNE of the paths (Fig. 5)
#
# `latent.latent_paths` runs the recognition network over every held-out
# episode and keeps the posterior mean of each step; `latent.project` embeds
# all those states together with t-SNE and splits them back into paths. Each
# path starts at the grasp (open circles); stars mark frames labelled +1 (the
# task has succeeded: stopped after the click, in the window), crosses −1
# (failure).
#
# What to look for: whether successful paths share a region the failed ones
# avoid, and whether the +1 and −1 frames gather in separate places — a latent
# space where "clicked and in the window" is a region is what lets a Q-function
# on top of it decide when to stop (notebook 04). t-SNE keeps neighbourhoods,
# not distances: read clusters, not the gaps between them.

# %%
panels = {}
for knob in KNOBS:
    val = splits[knob][1]
    paths = latent.latent_paths(models[knob], val)
    panels[knob] = dict(paths=latent.project(paths, seed=0, max_iter=500 if SMOKE else 1000),
                        success=val.success, rewards=val.rewards, states=paths)
figures.tsne_panels(panels).show()

# %% [markdown]
# The stirrer alone, larger:

# %%
p = panels["stirrer"]
figures.tsne_figure(p["paths"], p["success"], p["rewards"], title="stirrer: t-SNE of the inferred states "
                    "of held-out episodes (blue success, red failure)").show()

# %% [markdown]
# ## 3. Linear probes: what the state knows about the hidden mechanism
#
# A probe is a linear model fit from a representation to a quantity the
# robot never observes directly. We fit it on the training episodes and score
# it on the held-out ones:
#
# * **knob angle** (ridge regression, $R^2$): how far the knob has turned;
# * **clicked yet?** (logistic regression, accuracy over every step): whether
#   the click has happened by step $t$, the state the task is about;
# * **clicked yet, near the click** (the same classifier, scored only on the
#   steps within ±3 of each episode's click): where the decision to stop is made.
#
# Feature sets: the latent state $s_t$; the raw observation $o_t$ (one frame:
# what a memoryless controller has); the *phase counts*, the number of steps
# spent so far in each phase, which know the plan and nothing the fingers
# feel; and the phase counts joined with $s_t$. The knob angle is measured
# from where the knob rested at the grasp, so the rotating steps times the
# wrist's speed give it, up to the spread of the delivered speed (±25 % from
# episode to episode) and the pads' lag: the phase counts are a fair baseline
# for the angle. What they cannot know is when *this* episode's click
# happened: it depends on how much free travel the knob had before its
# mechanism (0–40°, the fan 0–100°), on the wrist speed and on the click's own
# angle (notebook 01, section 5), none of which the plan knows. Whether the
# state adds that is what the last panel compares.

# %%
def phase_counts(ds):
    """[N, T, 3]: steps spent so far in each phase (from the actions, which every model sees)."""
    return np.cumsum(np.eye(3)[ds.actions], axis=1) * ds.mask[..., None]


def feature_sets(model, ds):
    """Name -> per-episode features of every step."""
    states = latent.latent_paths(model, ds)
    counts = phase_counts(ds)
    joined = [np.concatenate([counts[i, : len(s)], s], axis=1) for i, s in enumerate(states)]
    return {"latent s_t": states, "raw o_t": ds.obs, "phase counts": counts, "phase counts + s_t": joined}


scores, clicked_probes = {}, {}
for knob in KNOBS:
    train, val = splits[knob]
    tables = {}
    for part, ds in (("train", train), ("val", val)):
        targets = {"angle": np.degrees(ds.truth["knob_angle"]), "clicked": latent.clicked_state(ds),
                   "near": latent.near_click(ds, radius=3)}
        tables[part] = {name: latent.step_table(f, ds, targets)
                        for name, f in feature_sets(models[knob], ds).items()}
    scores[knob] = {}
    for name in tables["train"]:
        (xa, ya, _), (xb, yb, _) = tables["train"][name], tables["val"][name]
        clicked = latent.fit_probe(xa, ya["clicked"], "classification")
        if name == "latent s_t":
            clicked_probes[knob] = clicked  # the explorer below reads it along each path
        near = yb["near"]
        scores[knob][name] = {
            "angle": latent.probe_score(xa, ya["angle"], xb, yb["angle"], "regression"),
            "clicked": clicked.score(xb, yb["clicked"]),
            "near": clicked.score(xb[near], yb["clicked"][near]) if near.any() else np.nan,
        }
    majority = max(yb["clicked"].mean(), 1 - yb["clicked"].mean())
    s = scores[knob]
    print(f"{knob}: knob angle R² {s['latent s_t']['angle']:.2f} from the state, "
          f"{s['raw o_t']['angle']:.2f} from the frame\n"
          f"    clicked yet? accuracy {s['latent s_t']['clicked']:.2f} from the state, "
          f"{s['raw o_t']['clicked']:.2f} from the frame (always guessing the majority: {majority:.2f})\n"
          f"    near the click: {s['phase counts']['near']:.2f} from the phase counts, "
          f"{s['phase counts + s_t']['near']:.2f} with the state added")
figures.probe_figure(scores, targets={"angle": "knob angle (R², held out)",
                                      "clicked": "clicked yet? (accuracy, held out)",
                                      "near": "clicked yet? within ±3 steps of the click"}).show()

# %% [markdown]
# How to read it: the numbers come from this run's short training and one
# seed, and a linear probe only sees what the state holds *linearly*, so they
# are a lower bound on what the state knows. A single raw frame cannot know
# how far the knob has turned; the state, which integrates frames and
# actions, can. Counting phases gives the angle up to the spread of the wrist
# speed; the question for control is the last panel, near the click, where the
# plan alone must guess when the click came.
# Notebook 04 puts a Q-function on the state, and notebook 05 measures the stop
# timing against the click (Table II).
#
# ## 4. Explore the paths
#
# **Latent explorer.** Each held-out stirrer episode is a path; hover one
# (or a start circle, a star, a cross) to preview it, click it to select that
# episode at the step you clicked. The step slider and ▶ walk along the
# selected episode: the yellow marker moves along its path, the frame the
# fingers recorded and the model's one-step prediction of it are drawn side
# by side, the linear probe of section 3 reads "has the click happened yet?"
# from the state (against the simulator's click, ground truth, dotted), and
# the cursor moves through the tactile signals. Switch the projection to PCA
# (computed from the states in an instant) to see the same paths without
# t-SNE's distortions.
#
# Widgets need a running kernel. A saved notebook reopened shows "Error
# displaying widget: model not found" here until the cell is run again; on
# the static docs page, the figures after the app show the same for one
# failed episode.

# %%
val = splits["stirrer"][1]
explorer = LatentExplorer(panels["stirrer"]["paths"], val, model=models["stirrer"],
                          states=panels["stirrer"]["states"], probe=clicked_probes["stirrer"])
failed = int(np.flatnonzero(~val.success)[0])
explorer.select(failed, t=int(max(val.truth["click_step"][failed], 0)))
explorer

# %%
explorer.static_figure().show()
figures.tactile_figure(val, failed, prediction=explorer.predictions(failed),
                       title=f"held-out stirrer episode {failed}: {val.truth['failure'][failed]}"
                             "<br><sup>dotted: the model's 1-step predictions</sup>").show()
