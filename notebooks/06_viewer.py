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
# # 06 · The 3D viewer
#
# **What this notebook teaches.** How to watch an episode in 3D: a
# PR2-style gripper turns the knob, each of its 2 × 22 fingertip cells
# coloured by its reading (red: more pressure than at grasp, blue: less), a
# label with the phase and the knob angle, and a lamp that lights at the
# click. The viewer (`haptic_click.widgets.viewer.KnobViewer`, built on
# [viser](https://viser.studio)) runs a small web server in the background:
# we start it on recorded episodes and on a closed-loop episode of the
# learned policy, drive it from Python, write a `.viser` recording that
# plays without Python, and stop it.
#
# **What it needs.** Notebook 01 (episodes and the fingertip layout) and
# notebook 05 (the learned policy in closed loop). The policy is the stirrer
# "ours" of `runs/reproduce` (its first seed, `reproduce.load_policy`) if
# `haptic-click reproduce` wrote it, else is trained here as in notebook 04
# (about a minute). With the environment variable `CI` set (the tests) the
# training is a couple of epochs; the server still starts and stops.
#
# The 3D view needs a browser connected to this kernel's machine, so it
# does not appear on the static docs page: there, the figures after each
# step show the same frame, and the docs' [3D replays](../../replays/) page
# plays recordings made with this viewer.

# %%
import dataclasses
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

import haptic_click as hc
from haptic_click.control.policy import LatentQPolicy, plan_hold_steps
from haptic_click.learn.qlearn import train_q
from haptic_click.reproduce import ReproduceConfig, checkpoint_dir, load_policy
from haptic_click.learn.train import train_elbo
from haptic_click.widgets import episodes, figures
from haptic_click.widgets.viewer import KnobViewer, record

SMOKE = "CI" in os.environ  # tests and CI: tiny budgets (the server still starts and stops)
torch.set_num_threads(1)  # small models: one thread is as fast, and much faster on a busy machine
figures.setup_notebook_plotly()  # plotly.js embedded once here: figures render offline
REPO = Path.cwd().parent if Path.cwd().name == "notebooks" else Path.cwd()
RUN = Path(os.environ.get("HC_REPRODUCE_RUN", REPO / "runs" / "reproduce"))  # `haptic-click reproduce --out`

# %% [markdown]
# ## 1. Episodes to show
#
# The viewer plays *episode dicts* (`haptic_click.widgets.episodes`): the
# frames, the phases and the simulator's ground truth (knob and wrist
# angles, click events), which poses the knob and the gripper. Here: a
# successful and a failed stirrer episode of the standard dataset, and a
# successful fan episode.

# %%
stirrer = hc.load_standard("knobs-v2", knob="stirrer")
fan = hc.load_standard("knobs-v2", knob="fan")
i_ok = int(np.flatnonzero(stirrer.success & (stirrer.truth["click_step"] >= 0))[0])
i_bad = int(np.flatnonzero(stirrer.truth["failure"] == "near_breaking")[0])
i_fan = int(np.flatnonzero(fan.success)[0])
shown = []
for ds, i in ((stirrer, i_ok), (stirrer, i_bad), (fan, i_fan)):
    ep = episodes.episode_from_dataset(ds, i)
    ep["name"] = f"{ep['knob']} #{i} (data)"
    shown.append(ep)
    print(f"{ep['name']:22s} {len(ep['obs']):3d} steps, click at step {ep['click_step']:3d}: {ep['outcome']}")

# %% [markdown]
# And one closed-loop episode of the learned policy ("ours": the deep POMDP
# and its Q-function, notebooks 04 and 05) on a fresh simulator episode.
# The policy sees only the frames; the ground truth is recorded for the
# viewer. We show the first of ten episode seeds on which it succeeds, or
# the tenth if it succeeds on none (its success *rate* is notebook 05's
# business).

# %%
policy = None
if not SMOKE:
    try:
        policy = load_policy(RUN, "stirrer", "ours")  # the run's first seed, as it was evaluated
        print(f"policy loaded from {checkpoint_dir(RUN, 'stirrer')}")
    except (FileNotFoundError, KeyError, ValueError) as err:  # no run there, or one of an older layout
        print(f"no policy to load from {RUN} ({err}): training one here")
if policy is None:
    train, val = stirrer.split(0.2, seed=0)
    if SMOKE:
        train, val = train[:32], val[:8]
    rcfg = ReproduceConfig.preset(quick=False, data_episodes=None)  # as notebook 04: on the standard data
    seed0 = rcfg.seeds[0]
    if SMOKE:
        rcfg = dataclasses.replace(rcfg, hidden_dim=32, elbo=dataclasses.replace(rcfg.elbo, epochs=2), ours_epochs=2)
    model = rcfg.ours_model(44, 3, seed0)
    train_elbo(model, train, val, rcfg.ours_elbo(seed0, "stirrer"), progress=False)
    q, _ = train_q(model, train, explore=True, progress=False,
                   config=dataclasses.replace(rcfg.q, seed=seed0, iterations=4 if SMOKE else rcfg.q.iterations))
    # as reproduce: hold for the recorded plans' median hold, then Q decides when to stop
    policy = LatentQPolicy(model, q, name="ours", hold_steps=plan_hold_steps(train) if rcfg.fixed_hold else None)
    print("policy trained here (as in notebook 04)")
for seed in range(10):
    closed = episodes.policy_episode("stirrer", policy, seed=seed)
    if closed["success"]:
        break
closed["name"] = f"stirrer seed {seed} (ours, closed loop)"
shown.append(closed)
print(f"{closed['name']}: {closed['outcome']}, click at step {closed['click_step']}, "
      f"stopped at step {closed['stop_step']}")

# %% [markdown]
# ## 2. Start the viewer
#
# `KnobViewer` binds to `127.0.0.1` (this machine only; it refuses
# `0.0.0.0`) on a free port (`port=0`) and returns at once: the server and
# the playback clock run on background threads, so the notebook stays
# free. Open the URL in a browser on the same machine (from another one:
# `ssh -L PORT:127.0.0.1:PORT`). The panel on the right has Play/Pause, a
# frame slider, the speed, looping and an episode menu; the scene can be
# orbited with the mouse.

# %%
viewer = KnobViewer(shown, host="127.0.0.1", port=0)
print(viewer.url)
print(viewer)

# %% [markdown]
# ## 3. Drive it from Python
#
# Everything the panel does is a method: `load(i)` shows episode `i` (or a
# new episode dict), `show_frame(t)` poses step `t`, `play()` / `pause()`.
# Here: the closed-loop episode, at the step of its click (its first step if
# it never clicked), with what the scene now shows.

# %%
viewer.load(len(shown) - 1)
t = max(closed["click_step"], 0)
viewer.show_frame(t)
print(f"frame {viewer.frame}: label {viewer.nodes['label'].text!r}, "
      f"click lamp {viewer.nodes['click_lamp'].color}")
print("first four cells of finger 1 (RGB):", [tuple(int(c) for c in viewer.nodes["cells"][k].color) for k in range(4)])

# %% [markdown]
# The same frame, statically: both fingertips in their layout, coloured by
# the same readings as the 3D cells.

# %%
what = "the click" if closed["click_step"] >= 0 else "no click in this episode: its first frame"
figures.fingertip_figure(closed["obs"][t], title=f"{closed['name']}, step {t} ({what})").show()

# %% [markdown]
# And the whole episode, with the Q-values that chose each phase and the
# frame shown in the viewer as the cursor:

# %%
figures.q_values_figure(closed["q_values"], closed["phase"], closed["chosen"], closed["dt"], closed["knob_angle"],
                        closed["click_step"], cursor=t,
                        title=f"{closed['name']}: {closed['outcome']} (cursor: the frame in the viewer)").show()

# %% [markdown]
# Playback runs in the background: play for half a second, then pause, and
# the notebook was never blocked. (Never write a `while True:` loop to
# keep a viewer alive: the server lives as long as the kernel, or until
# `stop()`.)

# %%
viewer.load(0)
viewer.play()
time.sleep(0.5)
viewer.pause()
print(f"after 0.5 s of playback: frame {viewer.frame} of {len(viewer.episode['obs']) - 1} "
      f"({viewer.episode['name']})")

# %% [markdown]
# ## 4. Recordings that play without Python
#
# `record(episode, "name.viser")` replays an episode through viser's scene
# serializer: the file plays in viser's own web client, on any static web
# server (the steps are in `haptic_click.widgets.viewer`'s module
# docstring; `record(episode, "name.html")` writes one self-contained page
# instead). The docs' [3D replays](../../replays/) page is built that way,
# and `python docs/make_replays.py --run runs/reproduce` records one success
# and one failure per knob of the learned policy for it.

# %%
with tempfile.TemporaryDirectory() as tmp:
    path = record(closed, Path(tmp) / "ours_stirrer.viser")
    print(f"{path.name}: {path.stat().st_size / 1024:.0f} kB for {len(closed['obs'])} steps")
    try:
        record(closed, path)
    except FileExistsError as err:  # recordings are never overwritten unless asked
        print("FileExistsError:", err)

# %% [markdown]
# ## 5. Stop the server
#
# `stop()` ends playback, joins its thread and frees the port (`with
# KnobViewer(...) as viewer:` does the same on leaving the block).

# %%
viewer.stop()
print(viewer)
