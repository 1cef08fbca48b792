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
# # 04 · Offline Q-learning in the learned state space (Algorithm 1)
#
# **What this notebook teaches.** How the paper turns a trained deep POMDP
# into a controller without ever touching the robot again (§III-E,
# Algorithm 1), one step at a time on the stirrer:
#
# 1. `D_gt`: every recorded transition $\langle s_t, a_{t+1}, r_{t+1}, s_{t+1}\rangle$,
#    with states from the recognition network, and what it holds;
# 2. `D_explore`: transitions *imagined* with the learned transition model
#    from the states of successful sequences, and how they differ from `D_gt`;
# 3. the Bellman target, computed by hand and by the library;
# 4. `train_q` with and without exploration;
# 5. the learned $Q(\text{stop}) - Q(\text{rotate})$ along held-out
#    successful and failed sequences, against the click.
#
# **What it needs.** Notebook 02 (the model, its ELBO) and notebook 03 (what
# the latent states look like). It trains one model as `haptic-click reproduce`
# does for "ours" (free nats 3, identity-initialised transition, its full
# budget: 16 epochs at a batch of 16 on the standard data) and two
# Q-networks: about two minutes on a CPU (1 min 49 s here, 79 s of it the
# model). With the environment variable `CI` set (the tests) a couple of epochs
# and iterations on a few episodes.

# %%
import dataclasses
import os

import numpy as np
import torch

import haptic_click as hc
from haptic_click.models.base import seeded_init
from haptic_click.learn.qlearn import (QNetwork, allowed_actions, bellman_targets, explore_transitions,
                                 recorded_transitions, train_q)
from haptic_click.learn.transitions import explore_starts, failed_stop_starts, near_successful_stops
from haptic_click.reproduce import ReproduceConfig
from haptic_click.learn.train import train_elbo
from haptic_click.widgets import control_figures, figures

SMOKE = "CI" in os.environ  # tests and CI: tiny budgets
torch.set_num_threads(1)  # small models: one thread is as fast, and much faster on a busy machine
figures.setup_notebook_plotly()  # plotly.js embedded once here: figures render offline
PHASES = hc.sim.PHASES

# %% [markdown]
# ## 1. A trained representation
#
# Q-learning runs on top of a trained model, which it never changes. We
# train the deep POMDP of notebook 02 with the two later-work helpers that
# `haptic-click reproduce` uses for "ours" (chosen by its ablation, and
# visible in `ReproduceConfig`): **free nats** (a per-step KL below 3 nats is
# not penalised, so the states are not squeezed towards the transition
# prior too early) and an **identity-initialised transition** (the
# transition starts as $s_t \approx s_{t-1}$ and learns a residual). Every
# setting is read from `ReproduceConfig.preset(quick=False)`, the budget of
# `haptic-click reproduce`, with its first seed, on the standard dataset
# (`data_episodes=None`: the preset's epochs for 200 + 200 sequences;
# `reproduce` itself collects four times as many and trains for the same
# gradient steps). As before, 20 % of the episodes are held out; the
# Q-functions below never see them.

# %%
data = hc.load_standard("knobs-v2", knob="stirrer")
train, val = data.split(0.2, seed=0)
if SMOKE:
    train, val = train[:32], val[:12]
rcfg = ReproduceConfig.preset(quick=False, data_episodes=None)  # reproduce's "ours", on the standard data
SEED = rcfg.seeds[0]  # its first seed, the split's seed above
if SMOKE:
    rcfg = dataclasses.replace(rcfg, hidden_dim=32, elbo=dataclasses.replace(rcfg.elbo, epochs=2), ours_epochs=2)
elbo_cfg = rcfg.ours_elbo(SEED, "stirrer")
model = rcfg.ours_model(44, 3, SEED)
history = train_elbo(model, train, val, elbo_cfg, progress=False)
model.eval()
print(f"{len(train)} training episodes ({int(train.success.sum())} successful), {len(val)} held out; "
      f"{len(history['epoch'])} epochs in {sum(history['time_s']):.0f} s, "
      f"validation ELBO {-history['val']['loss'][-1]:.2f} nats/step")

# %% [markdown]
# ## 2. `D_gt`: the recorded transitions
#
# Row $t$ of an episode is: phase $a_t$ executed, then $o_t$ read, $r_t$ the
# expert label (notebook 01). The recognition network gives a state $s_t$
# for every row from $o_{\le t}, a_{\le t}$; a *transition* pairs two
# consecutive rows: from $s_t$, the robot chose $a_{t+1}$, received
# $r_{t+1}$ and reached $s_{t+1}$. An episode of length $n$ gives $n - 1$
# of them; the last is terminal (`done`). As in the paper, the states are
# reparameterised samples $s_t = \mu_t + \sigma_t \odot \varepsilon$ (redrawn
# every few iterations by `train_q`), so Q-learning sees the model's
# uncertainty too.

# %%
gen = torch.Generator().manual_seed(0)
obs, acts = torch.as_tensor(train.obs), torch.as_tensor(train.actions)
with torch.no_grad():
    states = model.features(obs, acts, sample=True, generator=gen)  # [N, T, 16]
d_gt, from_success = recorded_transitions(states, train)
print(f"D_gt: {len(d_gt)} transitions = sum of (length - 1) = {int((train.lengths - 1).sum())}; "
      f"{from_success.float().mean():.0%} from successful sequences, {int(d_gt.done.sum())} terminal")
print(f"{'phase a_t':>10s} {'action a_t+1':>13s} {'r=-1':>6s} {'r=0':>6s} {'r=+1':>6s}")
for p in range(3):
    for a in range(p, 3):
        sel = (d_gt.phase == p) & (d_gt.a == a)
        if sel.any():
            counts = [int((d_gt.r[sel] == v).sum()) for v in (-1, 0, 1)]
            print(f"{PHASES[p]:>10s} {PHASES[a]:>13s} " + " ".join(f"{c:6d}" for c in counts))
control_figures.transition_mix_figure({"D_gt": d_gt}, title="D_gt: the recorded transitions of the "
                                      "training sequences").show()

# %% [markdown]
# What `D_gt` holds: mostly "keep doing what you do" (hold → hold,
# rotate → rotate), one hold → rotate per episode and one rotate → stop per
# episode that stopped. The plan only moves forward, so a phase is never
# followed by an earlier one. The rewards are sparse: a +1 appears once a
# sequence has stopped in the success window (and then at every stopped
# frame until the end), a −1 at failures. Nothing in `D_gt` says what would
# have happened had the robot stopped *earlier* or *later* in a given
# sequence: that is what exploration adds.
#
# ## 3. `D_explore`: imagined transitions
#
# Every iteration of Algorithm 1 starts from the states of the *successful*
# training sequences and picks an ε-greedy action (greedy on the current
# $Q$, uniformly random with probability ε among the phases at or after the
# current one). Where the action is the recorded one, the transition is
# the recorded one; where it differs, the reward is **−1** (deviating from a
# successful demonstration is penalised) and the next state comes from the
# learned transition $s_{t+1} = f_\mu(s_t, a)$. Here with a freshly
# initialised Q-network, as at the first iteration.

# %%
with seeded_init(0):
    q0 = QNetwork(model.feature_dim, model.n_actions, hidden=64)  # what train_q starts from
d_explore = explore_transitions(model, q0, d_gt, from_success, epsilon=rcfg.q.epsilon, generator=gen)
recorded_a = d_gt.a[from_success]
same = d_explore.a == recorded_a
print(f"D_explore: {len(d_explore)} transitions (one per transition of a successful sequence); "
      f"{same.float().mean():.0%} keep the recorded action (recorded reward and next state), "
      f"{(~same).float().mean():.0%} deviate (reward -1, imagined next state)")
control_figures.transition_mix_figure({"D_gt": d_gt, "D_explore (iteration 0)": d_explore},
                                      title="D_gt against D_explore: action mix and rewards").show()

# %% [markdown]
# The two sets differ where it matters: `D_explore` puts the −1 on the
# actions the demonstrations did *not* take — stopping in the middle of a
# successful rotation, or rotating on once it had stopped — which `D_gt`
# never shows. The greedy part follows the current Q, so the mix changes as
# Q learns (the last figure of section 5 shows it at the end of training).
#
# That −1 is not always right. A stop one or two steps before a stop that
# succeeded often comes after the click too, and would have succeeded; the
# paper's exploration marks it a failure, and the policy learns to wait.
# `reproduce` therefore starts `D_explore` from a slightly different set
# (`QConfig(explore_from="success+failed_stops", explore_margin=2)`): the
# successful sequences *without* their last 2 steps before the stop, plus the
# turning steps before every stop that the rewards show failed (the sequence
# went −1 only after it stopped: it stopped too soon, so any earlier stop
# would have been too soon as well). Both sets are read off the recorded
# actions and rewards alone:

# %%
near = near_successful_stops(train, rcfg.q.explore_margin)
failed = failed_stop_starts(train)
starts = explore_starts(train, rcfg.q.explore_from, rcfg.q.explore_margin)  # what train_q starts from
print(f"starts of D_explore: {int(from_success.sum())} in the paper; reproduce drops {int(near.sum())} "
      f"(the last {rcfg.q.explore_margin} steps before each successful stop) and adds {int(failed.sum())} "
      f"(before the failed stops): {int(starts.sum())}")

# %% [markdown]
# On the "tune" stream this brought the stops forward on every knob at the
# same or better success (the Concepts page on Q-learning has the table).
#
# The imagined next states are only as good as the learned transition. A
# quick check on the recorded transitions (posterior means this time):
# how far is $f_\mu(s_t, a_{t+1})$ from the state the recognition network
# actually inferred at $t+1$, compared with assuming nothing changes?

# %%
with torch.no_grad():
    means = model.features(obs, acts)
    tr_mean, _ = recorded_transitions(means, train)
    predicted = model.step(tr_mean.s, tr_mean.a)
err_model = (predicted - tr_mean.s2).norm(dim=1).mean().item()
err_copy = (tr_mean.s - tr_mean.s2).norm(dim=1).mean().item()
print(f"||f(s_t, a_t+1) - s_t+1||: {err_model:.3f} from the learned transition, "
      f"{err_copy:.3f} from s_t+1 = s_t (mean over {len(tr_mean)} recorded transitions): the learned "
      f"transition is {'better' if err_model < err_copy else 'no better'} than assuming no change")

# %% [markdown]
# This is a harsh test: $s_{t+1}$ is the *filtered* state, which already
# includes what the fingers felt at $t+1$, and no transition model can
# foresee the sensor noise. When the learned transition does no better
# than "nothing changes" (the line above says which it is in this run), the
# imagined next states of `D_explore` are close to copies of $s_t$, so what
# exploration mainly adds is the −1 on the deviating actions, not new places
# in the state space.
#
# ## 4. The Bellman target
#
# DQN regresses $Q(s_t, a_{t+1})$ on the target
#
# $$y = r_{t+1} + \gamma\,(1 - \text{done})\,\max_{a' \ge a_{t+1}} Q'(s_{t+1}, a')$$
#
# with $Q'$ a *target network*, a copy of $Q$ refreshed every few
# iterations. The max runs only over the phases still possible after
# $a_{t+1}$ (`allowed_actions`: the plan only moves forward), using nothing
# but the robot's own action history. By hand, against the library:

# %%
gamma = rcfg.q.gamma  # 0.9
q_target = q0  # at the first iteration the target network is the initial network
with torch.no_grad():
    next_q = q_target(d_gt.s2)  # [M, 3]
    ok = allowed_actions(torch.maximum(d_gt.a, d_gt.phase), 3)  # a' >= a_{t+1}
    by_hand = d_gt.r + gamma * (1 - d_gt.done) * next_q.masked_fill(~ok, -torch.inf).max(dim=1).values
library = bellman_targets(q_target, d_gt, gamma)
print("same targets:", torch.allclose(by_hand, library), "| first five:", np.round(library[:5].numpy(), 3))
print(f"with the initial network the targets are the rewards plus noise: "
      f"mean |y - r| = {(library - d_gt.r).abs().mean():.3f}")

# %% [markdown]
# At first $Q' \approx$ noise, so $y \approx r$: only the labelled frames
# carry value. Each refresh of the target network moves value one step
# further back in time, discounted by γ: after training, the value of the
# +1 frames at the end of a successful sequence reaches the decision to
# stop, several steps earlier (section 5, last figure but one).
#
# ## 5. Training, with and without exploration
#
# `train_q` repeats: (every `resample_every` iterations) redraw the states
# and rebuild `D_gt`; build `D_explore` with the current Q; take
# `updates_per_iteration` Adam steps on minibatches of
# `D_gt ∪ D_explore` minimising $(y - Q(s_t, a_{t+1}))^2$; refresh $Q'$
# every `target_every` iterations. "Without exploration" (the paper's
# ablation) trains on `D_gt` alone. Same seed, same everything else.

# %%
qcfg = dataclasses.replace(rcfg.q, seed=SEED, iterations=4 if SMOKE else rcfg.q.iterations)  # reproduce's QConfig
q_nets, q_hist = {}, {}
for name, explore in (("ours_no_explore", False), ("ours", True)):
    q_nets[name], q_hist[name] = train_q(model, train, explore=explore, config=qcfg, progress=False)
    h = q_hist[name]
    print(f"{name:16s} final TD loss {h['loss'][-1]:.3f}, mean max Q {h['mean_q'][-1]:+.3f}, "
          f"{h['n_gt'][-1]} + {h['n_explore'][-1]} transitions per iteration")
control_figures.q_history_figure(q_hist).show()

# %% [markdown]
# Reading the curves: the TD loss is not a measure of control quality (a
# Q that predicts its own targets well can still stop at the wrong time);
# it mostly shows whether the regression is stable. With exploration the
# mean value is lower: every deviation from a successful demonstration
# costs −1, so Q learns that most actions are worse than the recorded ones.
#
# The Bellman targets of section 4 again, now with the trained network as
# $Q'$, along one held-out successful sequence (posterior-mean states):

# %%
ok_val = np.flatnonzero(val.success & (val.truth["click_step"] >= 0))
i = int(ok_val[0]) if len(ok_val) else 0
with torch.no_grad():
    val_states = model.features(torch.as_tensor(val.obs), torch.as_tensor(val.actions))  # posterior means
    tr_i, _ = recorded_transitions(val_states[i:i + 1], val[[i]])
    y_i = bellman_targets(q_nets["ours"], tr_i, gamma)
    q_i = q_nets["ours"](tr_i.s).gather(1, tr_i.a[:, None]).squeeze(1)
control_figures.bellman_figure(tr_i.r.numpy(), y_i.numpy(), q_i.numpy(), click_step=int(val.truth["click_step"][i]),
                               stop_step=int(val.truth["stop_step"][i]),
                               title=f"held-out episode {i} (success): rewards, Bellman targets (trained Q') "
                                     "and Q of the recorded actions").show()

# %% [markdown]
# And `D_explore` built with the trained Q (its greedy part now prefers the
# recorded actions where they led to success):

# %%
d_explore_end = explore_transitions(model, q_nets["ours"], d_gt, from_success, epsilon=rcfg.q.epsilon, generator=gen)
control_figures.transition_mix_figure({"D_gt": d_gt, "D_explore (iteration 0)": d_explore,
                                       "D_explore (trained Q)": d_explore_end},
                                      title="D_explore at the first iteration and with the trained Q").show()

# %% [markdown]
# ## 6. Q along held-out sequences, against the click
#
# The decision that matters is *when to stop*: while rotating, a greedy
# policy stops at the first step where $Q(s_t, \text{stop}) > Q(s_t,
# \text{rotate})$. Below, that margin along every held-out sequence, from
# the posterior-mean states (what the policy computes online), aligned at
# the click. **The click time comes from the simulator's ground truth, and
# is used only to draw these figures**: neither the model nor Q ever reads
# it. Each line runs from the start of the rotation to the sequence's
# recorded stop (×), after which only "stop" is possible.

# %%
clicked = np.flatnonzero(val.truth["click_step"] >= 0)
stops = val.truth["stop_step"]
margins, first_positive = {}, {}
for name, q in q_nets.items():
    with torch.no_grad():
        qv = q(val_states).numpy()  # [N, T, 3]
    m = qv[..., 2] - qv[..., 1]
    lines = []
    for j in clicked:  # from the first rotating step to the recorded stop (or the end)
        end = int(stops[j]) + 1 if stops[j] >= 0 else int(val.lengths[j])
        line = m[j, :end].copy()
        line[: int(np.argmax(val.actions[j] >= 1))] = np.nan  # while holding, stop vs rotate is not the question
        lines.append(line)
    margins[f"{name}: Q(stop) − Q(rotate)"] = lines
    first = []
    for j in clicked:  # the first rotating step where a greedy policy would stop, relative to the click
        rot = np.flatnonzero(val.actions[j, : val.lengths[j]] == 1)
        pos = rot[m[j, rot] > 0]
        first.append(pos[0] - val.truth["click_step"][j] if len(pos) else np.nan)
    first_positive[name] = np.array(first, float)
control_figures.q_margin_figure(margins, val.success[clicked], val.truth["click_step"][clicked],
                                marks=stops[clicked], x_title="time from the click (s; click from ground truth)",
                                title="Q(stop) − Q(rotate) along held-out sequences that clicked, "
                                      "aligned at the click").show()
for name, d in first_positive.items():
    d = d[~np.isnan(d)]
    if len(d):
        print(f"{name:16s} margin first > 0 while rotating: median {np.median(d):+.0f} steps from the click "
              f"({np.mean(d < 0):.0%} of {len(d)} sequences before it)")
    else:
        print(f"{name:16s} margin never > 0 while rotating")

# %% [markdown]
# Two sequences in detail, a success and a failure, with the Q-values of
# every phase and the knob angle (ground truth, for the eye):

# %%
bad_val = np.flatnonzero(~val.success & (val.truth["click_step"] >= 0))
for j in ([i] + ([int(bad_val[0])] if len(bad_val) else [])):
    n = int(val.lengths[j])
    with torch.no_grad():
        qv = q_nets["ours"](val_states[j, :n]).numpy()
    figures.q_values_figure(qv, phase=val.actions[j, :n], knob_angle=val.truth["knob_angle"][j, :n],
                            click_step=int(val.truth["click_step"][j]),
                            title=f"ours, held-out episode {j}: {val.truth['failure'][j] or 'success'} "
                                  "(Q(s_t, a) scores a_t+1; angle and click: ground truth)").show()

# %% [markdown]
# How to read these figures. A good stopping rule has the margin cross zero
# just *after* the click on the successful sequences, and before the far
# wall on the failed ones; the printed summary says where this run's
# Q-functions cross it. Three patterns to look for, and where each comes
# from:
#
# * the margin stays negative through the rotation and jumps above zero at
#   the click: the state carries the click, and Q reads it;
# * the margin is already positive early in the rotation, before any click:
#   a greedy policy stops almost at once. This is the risk without
#   exploration. Nothing in `D_gt` says that stopping mid-rotation is bad:
#   the recorded rotate → stop transitions are more often rewarded than
#   penalised (of the 131 in the full stirrer training split, 78 are labelled
#   +1, 48 are 0 and 5 are −1; the table of section 2 counts this run's), and
#   the −1 of a stop that came too early arrives only at the later, stopped
#   frames (stop → stop), which Q must carry back through its own estimates.
#   `D_explore` puts a −1 directly on stopping mid-rotation, on the states
#   of successful sequences;
# * the margin rises smoothly with the time spent rotating and crosses zero
#   at about the same rotation time in every sequence, whether the click came
#   early or late: a rule closer to "stop after about this long" than to
#   "stop after the click". A rule that reads only the time spent rotating
#   is a blind timer, and in this simulator the click comes at a different
#   time in every episode (the knob's rest position and the wrist's speed
#   vary): the best blind timer succeeds on 41.5–43.8 % of fresh episodes
#   (the dataset's datasheet, `datasets/knobs-v2/README.md`; notebook 01,
#   section 5).
#
# How much the state knows about the click decides what Q can learn
# (notebook 03's probes).
#
# On recorded sequences the filter sees the recorded actions; on the robot it
# sees its own, which is a different distribution. Notebook 05 runs these
# policies in the simulator and measures what they actually do, against the
# blind timer, a simple threshold detector, the other baselines, the click
# oracle and the paper's Tables I and II.
