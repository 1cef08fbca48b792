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
# # 07 · Your own tactile recordings
#
# **What this notebook teaches.** How to learn the paper's representation from
# recordings of your own sensor (a Xela uSkin, a BioTac, a PR2's arrays) in a
# few lines: import CSV files laid out like a real robot log, with the robot's
# own velocities as continuous actions; split so that no recording is on both
# sides; fit a normaliser on the training split only; train `ours` and compare
# it with the persistence forecast `last_frame`. To have something to import,
# we first write a simulator dataset out as such a log, with the problems real
# logs have: two files per recording (tactile and robot state), the robot file
# one row short, the sensor's rows repeated 4× (a 20 Hz sensor in an 80 Hz
# log) and raw counts in the tens of thousands.
#
# **What it needs.** Notebook 01 (the data format) and 02 (the model). It
# trains one model on the CPU: about 2 minutes with the full budget; with the
# environment variable `CI` set (the tests) two epochs on a few recordings.

# %%
import csv
import os
import tempfile
from pathlib import Path

import numpy as np
import torch

import haptic_click as hc
from haptic_click.evaluate import prediction_error
from haptic_click.models import LastFramePredictor
from haptic_click.data.normalise import GraspRelative, check_scale
from haptic_click.reproduce import ReproduceConfig
from haptic_click.learn.train import train_elbo
from haptic_click.widgets import figures

SMOKE = "CI" in os.environ  # tests and CI: tiny budgets
torch.set_num_threads(1)
figures.setup_notebook_plotly()  # plotly.js embedded once here: figures render offline

# %% [markdown]
# ## 1. A robot log to import
#
# Each recording is a folder with `tactile.csv` (a time column and one column
# per taxel, `txl0 … txl21` and `txr0 … txr21`, in raw counts) and `robot.csv`
# (time, wrist joint position and velocity, finger opening and its velocity,
# the end-effector position, the expert's per-step label and the recording's
# success flag as text). The counts are the simulator's normalised frames
# times a per-channel gain plus an offset, as an uncalibrated sensor gives them.

# %%
sim = hc.load_standard(knob="stirrer")
k = 8 if SMOKE else 100
sim = sim.subset(np.sort(np.r_[np.flatnonzero(sim.success)[:k], np.flatnonzero(~sim.success)[:k]]))  # k of each
REPEAT, DT = 4, sim.meta["control_dt"]
rng = np.random.default_rng(0)
gain, offset = rng.uniform(3000, 8000, sim.obs_dim), rng.uniform(14000, 40000, sim.obs_dim)
taxels = [f"txl{j}" for j in range(22)] + [f"txr{j}" for j in range(22)]
log = Path(tempfile.mkdtemp(prefix="hc_log_"))


def write(path, header, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


for i in range(len(sim)):
    n = sim.lengths[i]
    counts = np.round(sim.obs[i, :n] * gain + offset)  # [n, 44] raw counts
    wrist = np.deg2rad(sim.truth["gripper_angle"][i, :n])
    wrist_v = np.diff(wrist, prepend=wrist[:1]) / DT
    grip = np.full(n, 0.02)  # finger opening (m): the grasp holds
    t = np.arange(n * REPEAT) * DT / REPEAT
    rec = log / f"rec{i:03d}"
    rec.mkdir()
    write(rec / "tactile.csv", ["t", *taxels], np.column_stack([t, np.repeat(counts, REPEAT, 0)]))
    rows = [[t[k], wrist[k // REPEAT], wrist_v[k // REPEAT], grip[k // REPEAT], 0.0, 0.55, 0.02, 0.9,
             int(sim.rewards[i, k // REPEAT]), str(bool(sim.success[i]))] for k in range(n * REPEAT - 1)]
    write(rec / "robot.csv", ["time", "wrist_q", "wrist_qd", "grip", "grip_v", "ee_x", "ee_y", "ee_z", "label",
                              "success"], rows)  # one row short, as a second logger often is
print(f"{len(sim)} recordings in {log}; {(log / 'rec000' / 'tactile.csv').read_text().splitlines()[1][:70]}...")

# %% [markdown]
# ## 2. Import
#
# `HapticDataset.from_csv` (or `haptic-click import LOG --out data.npz ...`)
# joins the two files of a recording by row, cutting both to the shorter
# (the stated rule; with a time column in every file, `time="t"` joins on it
# instead), picks columns by names or glob patterns, drops the repeated sensor
# rows (`dedupe=True`) and reads the success flags from text. The wrist and
# finger velocities are the actions: continuous vectors `[T, 2]`, which every
# model embeds as they are (the simulator's phases stay one-hot).

# %%
data = hc.HapticDataset.from_csv(log, obs="txl*,txr*", actions="wrist_qd,grip_v", rewards="label",
                                 success="success", dedupe=True)
print(data)
print("scale check:", check_scale(data))
assert (data.lengths == sim.lengths).all()  # one row per sensor reading again

# %% [markdown]
# ## 3. Split by recording, normalise with the training split
#
# `split(by="recording")` keeps every recording (and every window cut from
# it) on one side. The normaliser is fitted on the training split alone and
# applied to both, and to a live stream on the robot (`norm.stream()`):
# `GraspRelative` is the paper's relative-to-grasp scaling for any sensor.

# %%
train_raw, val_raw = data.split(0.2, seed=0, by="recording")
norm = GraspRelative().fit(train_raw)
train, val = norm(train_raw), norm(val_raw)
print(f"train {len(train)}, val {len(val)}; scale check after: {check_scale(train)}")
live = norm.stream(1)
online = np.stack([live.step(val_raw.obs[:1, t]) for t in range(val_raw.padded_length)], 1)
print("stream = batch:", np.allclose(online, val.obs[:1], atol=1e-5))

# %% [markdown]
# ## 4. Train `ours` and compare with persistence
#
# The `ours` of the README and of `haptic-click reproduce`
# (`ReproduceConfig.ours_model` and `ours_elbo`), built for continuous actions.

# %%
cfg = ReproduceConfig()
cfg.elbo.epochs, cfg.elbo.patience = (2, None) if SMOKE else (60, 15)
model = cfg.ours_model(data.obs_dim, data.n_actions, seed=0, continuous_actions=True)
history = train_elbo(model, train, val, cfg.ours_elbo(0), progress=False)
print(f"trained {len(history['epoch'])} epochs in {sum(history['time_s']):.0f} s")
results = {"ours": prediction_error(model, val, horizons=(1, 5, 10)),
           "last_frame": prediction_error(LastFramePredictor(data.obs_dim, data.n_actions, continuous_actions=True),
                                          val, horizons=(1, 5, 10))}
for name, err in results.items():
    print(f"{name:10s}", "  ".join(f"t+{h}: {m:.3f}" for h, (m, s) in err.items()))
figures.prediction_error_table(results, title="Your recordings: prediction error (normalised units)").show()
figures.elbo_figure(history).show()

# %% [markdown]
# ## 5. What to do with your own log
#
# ```bash
# haptic-click import LOG --out mine.npz --obs 'txl*,txr*' --actions 'qd*' --success dropped --dedupe
# haptic-click train --data mine.npz --normalise grasp --split-by recording --out runs/mine
# haptic-click evaluate prediction --run runs/mine
# ```
#
# Q-learning and the policies choose among discrete phases: with continuous
# actions they say so and stop. The representation itself (`model.features`)
# is what you keep.
