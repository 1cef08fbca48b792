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
# # 01 · The simulator and its data
#
# **What this notebook teaches.** A PR2-style gripper turns a knob "until it
# clicks" and feels the click only through two fingertip arrays of 22 pressure
# cells each (Sung, Salisbury & Saxena, ICRA 2017). Here we look at everything
# the learning notebooks rely on:
#
# 1. the three knob mechanisms (detent torque against angle);
# 2. the fingertip layout;
# 3. what successful and failed episodes feel like, for each knob;
# 4. every failure mode in the standard dataset;
# 5. what the paper's normalisation does to the raw counts;
# 6. the dataset format, and how to build one from your own recordings;
# 7. two apps: a tactile scrubber and a knob lab.
#
# **What it needs.** Only the package with its notebook extras
# (`pip install -e ".[notebooks]"`) and the standard dataset `knobs-v2`
# (shipped in `datasets/`, regenerated automatically if absent). No training:
# it runs in well under a minute. With the environment variable `CI` set it
# shrinks its budgets further (that is how the tests run it).

# %%
import os
import tempfile

import numpy as np

import haptic_click as hc
from haptic_click.widgets import episodes, figures
from haptic_click.widgets.apps import KnobLab, TactileScrubber

SMOKE = "CI" in os.environ  # tests and CI: smaller budgets
figures.setup_notebook_plotly()  # plotly.js embedded once here: figures render offline

# %% [markdown]
# ## 1. Three knobs, three mechanisms
#
# The simulator integrates the knob at 1 kHz:
#
# $$J\,\ddot\theta = \tau_c - \tau_\text{detent}(\theta) - \tau_\text{wall}(\theta)
#   - T_c \tanh(\dot\theta/\omega_c) - b\,\dot\theta,
# \qquad \tau_c = k_s(\theta_g - \theta - \delta)$$
#
# where $\theta_g$ is the wrist angle and $\delta$ the slip between pads and
# knob (the grasp sticks while $|\tau_c|$ stays below its torsional friction
# limit). The *detent* torque is what makes a click: it rises over most of
# the click angle, then drops faster than the finger coupling can follow — a
# snap-through. The **stirrer** and the **speaker** are on/off switches with
# walls at both ends; the **fan** is a rotary selector with stoppable wells
# at 0°, 45° and 90°, and the task is to settle in the 45° well.
#
# Every episode draws its own variation of the mechanism (grey lines), so no
# two clicks are alike.

# %%
for name, spec in hc.sim.KNOBS.items():
    lo, hi = spec.success_window_deg()
    print(f"{name:8s} {spec.shape:9s} {spec.mechanism:6s} peak {1e3 * spec.detent_peak_nm:5.0f} mN·m, "
          f"success window {lo:.0f}-{hi:.0f} deg, far wall at {spec.wall_deg:.0f} deg")
figures.detent_torque_figure(n_episodes=3 if SMOKE else 8, seed=0).show()

# %% [markdown]
# ## 2. The fingertip
#
# Each PR2 fingertip has 15 pad cells (5 rows × 3 columns, 1600 counts/N),
# two side cells (400 counts/N), four tip cells and one back cell
# (600 counts/N). The layout comes from the robot's driver geometry
# (`haptic_click/sim/pr2_fingertip_layout.csv`). The second finger is the
# first mirrored, so one table describes both: an observation is 44 values,
# cells 0–21 for finger 1 and 22–43 for finger 2. The figure draws each finger
# in its own frame (see `figures.fingertip_geometry` for how the tip and back
# cells are unfolded).

# %%
figures.fingertip_figure().show()

# %% [markdown]
# The same layout coloured by one frame: the stirrer's line contact just
# after the click (red: more pressure than at grasp, blue: less).

# %%
data = {knob: hc.load_standard("knobs-v2", knob=knob) for knob in hc.sim.KNOBS}
stirrer = data["stirrer"]
i_ok = int(np.flatnonzero(stirrer.success & (stirrer.truth["click_step"] >= 0))[0])
click = int(stirrer.truth["click_step"][i_ok])
figures.fingertip_figure(stirrer.obs[i_ok, click], title=f"stirrer episode {i_ok}, at the click (step {click})").show()

# %% [markdown]
# ## 3. What success and failure feel like
#
# An episode is a sequence of 50 ms control steps: the gripper **holds**,
# **rotates** at a fixed speed, then **stops** (the shaded phases). The top
# row summarises the 44 cells (mean pressure of each pad and the left/right
# column asymmetry, which the carried torque tilts and the click flips for a
# frame or two); the middle row shows every cell; the bottom row is the
# simulator's ground truth, which no model ever sees. Green triangles mark the
# frames the expert labels +1 (the task has succeeded: stopped after the click,
# with the knob in its stoppable window), black crosses −1 (from the first
# failure on).

# %%
for knob, ds in data.items():
    ok = int(np.flatnonzero(ds.success)[0])
    bad = int(np.flatnonzero(~ds.success)[0])
    for i in (ok, bad) if not SMOKE or knob == "stirrer" else (bad,):
        figures.tactile_figure(ds, i).show()

# %% [markdown]
# ## 4. Every failure mode
#
# The chance controller stops after a random rotation, so the data holds every
# way of failing: stopping before the click (`insufficient_rotation`), pushing
# on the far wall (`wall_push`, `near_breaking` when the wall torque gets
# dangerous), turning past the stoppable range (`excessive_rotation`), a second
# click of the fan (`second_click`), the fan stuck between wells (`stuck`), and
# the grasp slipping (`slip`). `truth["failure"]` names the reason of each
# episode (`""` for a success).

# %%
for knob, ds in data.items():
    reasons, counts = np.unique(ds.truth["failure"], return_counts=True)
    print(knob, {str(r) or "success": int(c) for r, c in zip(reasons, counts)})
figures.failure_gallery_figure(data).show()

# %% [markdown]
# ## 5. What normalisation does
#
# The arrays report raw integer counts: every cell has its own offset (here
# 400–3000 counts) and gain, plus noise, drift, creep and hysteresis. The
# paper's normalisation makes episodes comparable: subtract the reading at
# grasp, scale each cell so that the stationary readings of the hold stay
# within ±0.05, clip to [−1, 1]. `BatchSim.raw` keeps the raw counts of the
# latest frame next to the normalised observation.

# %%
sim = hc.sim.BatchSim("stirrer", seeds=[3])
obs0 = sim.reset()
print("raw counts, first 6 cells:", sim.raw[0, :6])
print("normalised, first 6 cells:", np.round(obs0[0, :6], 3))
figures.normalisation_figure(episodes.simulate_episode("stirrer", seed=3)).show()

# %% [markdown]
# ## 6. The dataset format
#
# A `HapticDataset` holds padded arrays; row `t` of an episode follows one
# convention everywhere: phase `a_t` was executed for 50 ms, then `o_t` was
# read, and `r_t` is the expert label (row 0 is the frame at reset, with
# `a_0 = 0`).
#
# | field | dtype, shape | meaning |
# |---|---|---|
# | `obs` | float32 `[N, T, D]` | normalised frames (zeros after `lengths`) |
# | `actions` | int64 `[N, T]` | executed phase: 0 hold, 1 rotate, 2 stop |
# | `rewards` | int8 `[N, T]` | expert label −1 / 0 / +1 |
# | `lengths` | int64 `[N]` | valid steps of each episode |
# | `success` | bool `[N]` | episode outcome |
# | `truth` | dict of `[N]` / `[N, T]` | ground truth (models never read it) |
# | `meta` | dict | knob, seed, how it was made |

# %%
print(stirrer)
print({k: (v.dtype.str, v.shape) for k, v in stirrer.truth.items()})
batch = next(stirrer.batches(8, seed=0))
print({k: tuple(v.shape) for k, v in batch.items()})  # torch tensors, trimmed to the longest episode

# %% [markdown]
# ### Your own recordings
#
# Nothing in the models assumes the PR2: `HapticDataset.from_arrays` takes a
# list of ragged `[T_i, D]` arrays of any width `D` and any number of actions.
# Here: three made-up recordings from a 7-cell sensor with 4 actions.

# %%
rng = np.random.default_rng(0)
lengths = [12, 9, 15]
my_obs = [np.tanh(rng.normal(size=(n, 7)).cumsum(0) * 0.2) for n in lengths]
my_actions = [np.minimum(np.arange(n) // 4, 3) for n in lengths]  # 4 phases, forward only
my_rewards = [np.r_[np.zeros(n - 2), 1, 1] for n in lengths]
mine = hc.HapticDataset.from_arrays(my_obs, my_actions, rewards=my_rewards, success=[True, False, True],
                                    meta={"sensor": "my 7-cell array"})
print(mine)
with tempfile.TemporaryDirectory() as tmp:
    path = mine.save(os.path.join(tmp, "mine.npz"))
    again = hc.HapticDataset.load(path)
    print("round trip equal:", np.array_equal(again.obs, mine.obs), again.n_actions, again.lengths)
try:
    hc.HapticDataset.from_arrays(my_obs, [a + 3 for a in my_actions], n_actions=4)
except hc.DatasetError as err:  # bad data is refused with a message naming the field
    print("DatasetError:", err)

# %% [markdown]
# The models take any width: `HapticPOMDP(obs_dim=mine.obs_dim, n_actions=mine.n_actions)`
# trains on this dataset exactly as on the knobs (notebook 02).
#
# ## 7. Apps
#
# **Tactile scrubber.** Both fingertips in their layout, coloured by pressure,
# with a time slider (and a play button) over the episode's signals. Pick an
# episode with the top slider. Widgets need a running kernel: on the static
# docs page the figure below the app shows the same thing at the click.

# %%
scrubber = TactileScrubber(stirrer, episode=i_ok)
scrubber.slider.value = click
scrubber

# %%
scrubber.static_figure().show()

# %% [markdown]
# **Knob lab.** Change the knob's detent strength, where its click starts,
# its friction and the grasp force; one episode with a fixed seed and plan is
# re-simulated at every change (`BatchSim` on `spec.replace(...)`). Try a
# weak grasp (2 N): the pads slip before the click.

# %%
lab = KnobLab("stirrer", seed=0)
lab

# %%
lab.static_figure().show()
lab.grasp.value = 2.0  # what the slider does, from code
print(lab.episode["outcome"])
lab.static_figure().show()
