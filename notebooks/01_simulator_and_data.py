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
# 5. why the task needs touch: what varies from episode to episode, and what
#    a blind timer and a click oracle achieve beside chance;
# 6. what the paper's normalisation does to the raw counts;
# 7. the dataset format, and how to build one from your own recordings;
# 8. two apps: a tactile scrubber and a knob lab.
#
# **What it needs.** Only the package with its notebook extras
# (`pip install -e ".[notebooks]"`) and the standard dataset `knobs-v2`
# (shipped in `datasets/`, regenerated automatically if absent). No training.
# With the full budget it takes a few minutes on a CPU, almost all of it the
# blind-timer sweep of section 5 (tens of thousands of simulated episodes per
# knob); with the environment variable `CI` set it shrinks its budgets
# further (that is how the tests run it).

# %%
import os
import tempfile

import numpy as np
import plotly.graph_objects as go
from IPython.display import Markdown, display
from plotly.subplots import make_subplots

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
# two clicks are alike. The angle is counted from where the mechanism starts:
# in every episode the knob also rests somewhere in its free travel before
# that point (section 5), a stretch the figure leaves out so that the curves
# line up with the nominal one (blue).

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
# **rotates** at the plan's nominal speed (what the wrist delivers varies from
# episode to episode, section 5), then **stops** (the shaded phases). The top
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
# ## 5. Why touch is needed
#
# Three things the robot cannot see change from episode to episode
# (`truth["free_travel_deg"]`, `truth["speed_dps"]`, `truth["k_s"]`, one value
# per episode, for plots only):
#
# * the knob's **rest position**: how much free travel is left before the
#   mechanism starts, uniform in 0–40° for the stirrer and the speaker and in
#   0–100° (the fan's OFF dwell) for the fan;
# * the wrist's **delivered speed**: the plan's nominal speed ±25 %;
# * the **pad compliance**: the finger-knob coupling $k_s$ is 0.15–0.35
#   N·m/rad per newton of grasp force, so the knob lags the wrist more under
#   a light grasp.
#
# The rest position and the wrist speed, on top of the click's own angle
# (which varies by ±15 %, the speaker's by ±25 %), decide how long the wrist
# must turn before the click, so the click comes at a different wrist time in
# every episode. Below, for the episodes of the dataset that clicked: the
# rotation time before the click (the chance controller's random hold is left
# out: the time counts rotating steps only), and that time against the rest
# position, coloured by the wrist speed.

# %%
fig = make_subplots(rows=2, cols=3, subplot_titles=list(data), vertical_spacing=0.16, horizontal_spacing=0.06)
speeds = np.concatenate([ds.truth["speed_dps"] for ds in data.values()])
for col, (knob, ds) in enumerate(data.items(), 1):
    clicked = np.flatnonzero(ds.truth["click_step"] >= 0)
    rot_s = np.array([(ds.actions[i, : ds.truth["click_step"][i] + 1] == 1).sum() for i in clicked]) * 0.05
    rest, speed = ds.truth["free_travel_deg"][clicked], ds.truth["speed_dps"][clicked]
    fig.add_trace(go.Histogram(x=rot_s, xbins=dict(size=0.1), marker_color="#1f77b4", name=knob,
                               showlegend=False), row=1, col=col)
    fig.add_trace(go.Scatter(x=rest, y=rot_s, mode="markers", name=knob, showlegend=False,
                             marker=dict(size=6, color=speed, colorscale="Viridis", cmin=speeds.min(),
                                         cmax=speeds.max(), showscale=col == 3,
                                         colorbar=dict(title="wrist deg/s", len=0.45, y=0.22)),
                             hovertemplate="rest %{x:.0f} deg, click after %{y:.2f} s of rotation, "
                                           "wrist %{marker.color:.0f} deg/s<extra></extra>"), row=2, col=col)
    fig.update_xaxes(title_text="rotation before the click (s)", row=1, col=col)
    fig.update_xaxes(title_text="rest position: free travel (deg)", row=2, col=col)
    print(f"{knob:8s} {len(clicked):3d} episodes clicked; rotation before the click "
          f"{rot_s.min():.2f}-{rot_s.max():.2f} s (median {np.median(rot_s):.2f} s); "
          f"rest position {ds.truth['free_travel_deg'].min():.0f}-{ds.truth['free_travel_deg'].max():.0f} deg, "
          f"wrist {ds.truth['speed_dps'].min():.0f}-{ds.truth['speed_dps'].max():.0f} deg/s, "
          f"k_s {ds.truth['k_s'].min():.2f}-{ds.truth['k_s'].max():.2f} N·m/rad")
fig.update_yaxes(title_text="episodes", row=1, col=1)
fig.update_yaxes(title_text="rotation before the click (s)", row=2, col=1)
fig.update_layout(height=640, title="When the click comes: spread over episodes (top) and what moves it "
                  "(bottom; colour: delivered wrist speed)")
fig.show()

# %% [markdown]
# These are the chance controller's episodes, which stop after a random
# rotation: an episode whose click would have come late is more often one that
# stopped before it, so the spread of all clicks is wider than what this
# dataset shows.
#
# How much does this hurt a robot that does not feel? Three references, on
# fresh simulator episodes (`hc.sim.calibration_table`):
#
# * **chance**: the paper's data-collection controller (a random rotation);
# * the **best blind timer**: hold $h$ steps, rotate $r$ steps, stop, with
#   the plan $(h, r)$ that succeeds most often on these very episodes
#   (`hc.sim.NominalPlan`; chosen on the episodes it is scored on, so
#   optimistic): the best a stopwatch can do;
# * the **click oracle**: stop $k$ steps after the simulator's click
#   (`hc.sim.ClickOracle`, with the best $k$ of 0–3). It reads the ground
#   truth, so it is not a policy: it is what a perfect sense of the click can
#   reach.
#
# The dataset's datasheet (`datasets/knobs-v2/README.md`, 400 episodes per
# knob) measured the best blind timer at 42.8 / 43.8 / 41.5 %
# (stirrer / speaker / fan), the oracle at 100 / 100 / 99.5 % and chance at
# 29.2 / 28.2 / 34.2 %. Here the same table on fewer episodes (and in smoke
# mode on a coarser grid of plans), so its numbers differ somewhat from the
# datasheet's.

# %%
N_CAL = 40 if SMOKE else 200  # fresh episodes per knob
SWEEP = dict(holds=(5,), rotates=range(4, 81, 4)) if SMOKE else {}  # {}: the default sweep
ROTATES = list(SWEEP.get("rotates", hc.sim.calibration.TIMER_ROTATES))
calibration = {knob: hc.sim.calibration_table(knob, n_episodes=N_CAL, seed=0, **SWEEP) for knob in data}


def pct(row):
    return f"{row['rate']:.1%} [{row['ci95'][0]:.1%}, {row['ci95'][1]:.1%}]"


lines = ["| knob | chance | best blind timer (plan) | click oracle (best k) | oracle at k = 0 / 1 / 2 / 3 |",
         "|---|---|---|---|---|"]
for knob, c in calibration.items():
    h, r = c["timer"]["plan"]
    by_k = " / ".join(f"{v:.0%}" for v in c["oracle"]["by_k"].values())
    lines.append(f"| {knob} | {pct(c['chance'])} | {pct(c['timer'])} (hold {h}, rotate {r}) | "
                 f"{pct(c['oracle'])} (k = {c['oracle']['k']}) | {by_k} |")
display(Markdown(f"Success rate on {N_CAL} fresh episodes per knob (95 % Wilson intervals):\n\n"
                 + "\n".join(lines)))

# %% [markdown]
# The success rate of every blind timer, against how long it rotates (with
# the hold of the best plan), on the same episodes: the curve's peak is the
# table's timer. Dashed: the click oracle; dotted: chance.

# %%
seeds = hc.sim.episode_seeds(0, "evaluate", 0, N_CAL)  # the episodes calibration_table ran
fig = make_subplots(rows=1, cols=3, shared_yaxes=True, horizontal_spacing=0.04,
                    subplot_titles=[f"{knob} (hold {c['timer']['plan'][0]} steps)"
                                    for knob, c in calibration.items()])
for col, (knob, c) in enumerate(calibration.items(), 1):
    hold = c["timer"]["plan"][0]
    rates = hc.sim.timer_sweep(knob, seeds, holds=(hold,), rotates=ROTATES)[0]
    fig.add_trace(go.Scatter(x=ROTATES, y=rates, mode="lines+markers", name="blind timer", marker=dict(size=4),
                             line=dict(color="#1f77b4"), showlegend=col == 1,
                             hovertemplate="rotate %{x} steps: %{y:.1%}<extra>blind timer</extra>"),
                  row=1, col=col)
    for name, rate, dash, color in (("click oracle", c["oracle"]["rate"], "dash", "#2ca02c"),
                                    ("chance", c["chance"]["rate"], "dot", "#7f7f7f")):
        fig.add_trace(go.Scatter(x=[ROTATES[0], ROTATES[-1]], y=[rate, rate], mode="lines", name=name,
                                 line=dict(color=color, dash=dash), showlegend=col == 1,
                                 hovertemplate=f"{name}: {rate:.1%}<extra></extra>"), row=1, col=col)
    fig.update_xaxes(title_text="rotation steps of the timer (50 ms each)", row=1, col=col)
fig.update_yaxes(title_text="success rate", tickformat=".0%", range=[0, 1.05], row=1, col=1)
fig.update_layout(height=420, title=f"Blind timers against the click oracle and chance ({N_CAL} episodes per knob)",
                  legend=dict(orientation="h", y=-0.25))
fig.show()

# %% [markdown]
# No fixed duration works for most episodes: the rotation that reaches one
# episode's click stops short of the next one's, or pushes it into the wall
# (or, on the fan, into its second click). The oracle shows that the
# information is there, in the click itself: stopping just after it succeeds
# almost always. On the fan it must keep turning a few steps after the click
# (the datasheet's oracle succeeds in 19.2 % of the episodes at $k = 0$, in
# 99.5 % at $k = 3$): the click is the knob leaving the OFF well's capture,
# and the knob still has to reach the 45° well. Between the two lies what a
# policy can gain from touch; the datasheet's simple threshold detector
# (stop at the first large frame-to-frame change) reaches 78.5 / 52.2 /
# 60.0 %. Notebook 05 puts the learned policies on the same scale.

# %% [markdown]
# ## 6. What normalisation does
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
# ## 7. The dataset format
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
# ## 8. Apps
#
# **Tactile scrubber.** Both fingertips in their layout, coloured by pressure,
# with a time slider (and a play button) over the episode's signals. Pick an
# episode with the top slider. Widgets need a running kernel: on the static
# docs page the figure below the app shows the same thing at the click.
# A saved notebook reopened shows "Error displaying widget: model not found"
# in the app's cell until the cell is run again (the widgets live in the kernel).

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
# A saved notebook reopened shows "Error displaying widget: model not found"
# in the app's cell until the cell is run again (the widgets live in the kernel).

# %%
lab = KnobLab("stirrer", seed=0)
lab

# %%
lab.static_figure().show()
lab.grasp.value = 2.0  # what the slider does, from code
print(lab.episode["outcome"])
lab.static_figure().show()
