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
# # 05 · Closed loop: every policy on the simulator, and the paper's tables
#
# **What this notebook teaches.** What the learned policies actually do when
# they drive the gripper, measured the way the paper does (§IV): every
# policy runs on fresh simulator episodes it has never seen, and the
# simulator's ground truth scores them. We reproduce Table I (prediction
# error, closed-loop success) and Table II (stop time against the click)
# beside the paper's numbers, look at *how* each policy fails, and step
# through one episode of the learned policy.
#
# The policies: **chance** (the data-collection controller: the nominal
# plan with a random rotation), **threshold** (stop at the first large
# change of the tactile frame during rotation, tuned on the training data:
# a baseline of ours, not the paper's), **non-recurrent** (Embed-to-Control
# style encoder of the last 5 frames + Q-learning), **LSTM** (DeepMPC-style
# recurrent predictor + Q-learning), **ours without exploration** and
# **ours** (the deep POMDP + Algorithm 1, notebook 04).
#
# **What it needs.** Notebooks 02 and 04. The numbers come from
# `haptic-click reproduce` (all three knobs): if `runs/reproduce/results.json`
# exists (written by `haptic-click reproduce --out runs/reproduce`), it is
# loaded with its checkpoints; otherwise the `--quick` preset runs here for
# one knob (about a minute on a CPU). With the environment variable `CI` set
# (the tests) a tiny budget of one epoch and a few episodes, whose numbers
# mean nothing.

# %%
import dataclasses
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from IPython.display import Markdown, display

import haptic_click as hc
from haptic_click.closed_loop import closed_loop
from haptic_click.policy import LatentQPolicy, ThresholdPolicy, plan_hold_steps
from haptic_click.qlearn import QConfig, load_q
from haptic_click.reproduce import KNOBS, PAPER, ROWS, ReproduceConfig, run_knob, tables_markdown
from haptic_click.sim import ChanceController, episode_seeds
from haptic_click.train import ELBOConfig, load_checkpoint
from haptic_click.widgets import control_figures, episodes, figures
from haptic_click.widgets.apps import PolicyStepper

SMOKE = "CI" in os.environ  # tests and CI: tiny budgets
torch.set_num_threads(1)  # small models: one thread is as fast, and much faster on a busy machine
figures.setup_notebook_plotly()  # plotly.js embedded once here: figures render offline
REPO = Path.cwd().parent if Path.cwd().name == "notebooks" else Path.cwd()
RUN = Path(os.environ.get("HC_REPRODUCE_RUN", REPO / "runs" / "reproduce"))  # `haptic-click reproduce --out`

# %% [markdown]
# ## 1. The results: loaded, or reproduced here for one knob
#
# `haptic_click.reproduce.run_knob` does everything for one knob: train the
# representations on the training split (80 %), measure prediction on the
# held-out split, learn the Q-functions offline, tune the threshold, and run
# every policy closed loop on fresh episodes (the simulator's "evaluate"
# seed stream, which never overlaps the data). `haptic-click reproduce` runs
# it for each knob and writes `results.json` (and `tables.md`).

# %%
def as_results(per_knob, cfg, wall_time_s):
    """run_knob outputs -> the results.json layout that `tables_markdown` reads."""
    res = {"prediction": {}, "success": {}, "timing": {}, "timing_by_row": {}}
    for knob, r in per_knob.items():
        res["prediction"][knob], res["success"][knob] = r["prediction"], r["success"]
        res["timing"][knob], res["timing_by_row"][knob] = r["timing"]["ours"], r["timing"]
    res["config"] = json.loads(json.dumps(dataclasses.asdict(cfg), default=str))
    res["versions"] = {"haptic_click": hc.__version__, "python": platform.python_version(),
                       "torch": torch.__version__, "numpy": np.__version__}
    res["wall_time_s"] = wall_time_s
    return res


scratch = tempfile.TemporaryDirectory(prefix="hc_nb05_")  # checkpoints of a run made here (removed at the end)
if SMOKE:
    source = "a tiny smoke-test budget (the numbers mean nothing)"
    cfg = ReproduceConfig.preset(quick=True, knobs=("stirrer",), episodes=12, hidden_dim=32,
                                 elbo=ELBOConfig(epochs=1, patience=None), q=QConfig(iterations=2))
elif (RUN / "results.json").exists():
    source = f"{RUN / 'results.json'} (haptic-click reproduce)"
    results = json.loads((RUN / "results.json").read_text())
    cfg = ReproduceConfig.preset(quick=results["config"]["quick"], seed=results["config"]["seed"],
                                 knobs=tuple(results["config"]["knobs"]), episodes=results["config"]["episodes"],
                                 val_fraction=results["config"]["val_fraction"])
    run_dir = RUN
else:
    source = "the --quick preset, run here for the stirrer"
    cfg = ReproduceConfig.preset(quick=True, knobs=("stirrer",))
if SMOKE or not (RUN / "results.json").exists():
    start = time.perf_counter()
    run_dir = Path(scratch.name)
    per_knob = {k: run_knob(k, cfg, run_dir, progress=False) for k in cfg.knobs}
    results = as_results(per_knob, cfg, time.perf_counter() - start)
KNOB = cfg.knobs[0]  # the knob of the policy stepper (section 5)
print(f"results from {source}: knobs {list(results['success'])}, "
      f"{results['success'][KNOB]['ours']['episodes']} evaluation episodes per cell, "
      f"{results['wall_time_s']:.0f} s")

# %% [markdown]
# ## 2. Tables I and II, beside the paper
#
# `tables_markdown` writes the same tables as `tables.md`. Two caveats when
# comparing with the paper. The prediction errors are in this simulator's
# normalised units, not the paper's (compare how they grow with the
# horizon, not their size). The paper ran at least 15 real episodes per
# knob; here each cell has 100 or more simulated ones, hence the Wilson
# intervals.

# %%
tables = tables_markdown(results)
display(Markdown(tables.split("## Configuration")[0]))

# %%
control_figures.paper_success_figure(results["success"], PAPER["success"], KNOBS).show()
for knob in results["prediction"]:
    figures.prediction_error_bars(results["prediction"][knob],
                                  title=f"{knob}: multi-step prediction error on held-out sequences "
                                        "(Table I, left)").show()

# %% [markdown]
# ## 3. Every policy in the simulator
#
# The table's closed-loop rows, run again here so that we can look inside
# them. For each knob of the results the policies are rebuilt from the
# run's checkpoints (`<knob>/ours.pt`, `<knob>/q_ours.pt`, ...), the
# threshold is tuned again on the same training split, and `closed_loop`
# runs each one on the same evaluation episodes, as a batch (one batched
# simulator, one batched policy step for all running episodes).
# Everything is seeded, so the rates must be the table's.
# `keep_rollout=True` keeps the episodes, with the simulator's ground truth,
# to see where each policy stops.
#
# Every `LatentQPolicy` here chooses every phase greedily on its Q,
# including when to start rotating (`hold_steps=None`, as in `reproduce`).

# %%
def training_split(knob):
    data = hc.load_standard("knobs-v2", knob) if cfg.seed == 0 else hc.sim.collect(knob, 100, 100, seed=cfg.seed,
                                                                                   progress=False)
    return data.split(cfg.val_fraction, seed=cfg.seed)[0]


def make_policy(knob, row, train, hold_steps=None):
    """A fresh policy of a table row (the chance controller's random plans restart from its seed)."""
    if row == "chance":
        return ChanceController(knob, episode_seeds(cfg.seed, "controller", 0, 1)[0])
    if row == "threshold":
        return ThresholdPolicy.fit(train)
    name = "ours" if row.startswith("ours") else row
    return LatentQPolicy(load_checkpoint(run_dir / knob / f"{name}.pt"), load_q(run_dir / knob / f"q_{row}.pt"),
                         name=row, hold_steps=hold_steps)


trains = {knob: training_split(knob) for knob in results["success"]}
runs = {}  # knob -> row -> closed_loop result
for knob, train in trains.items():
    runs[knob] = {}
    n_episodes = results["success"][knob]["ours"]["episodes"]
    for row in ROWS:
        start = time.perf_counter()
        r = runs[knob][row] = closed_loop(make_policy(knob, row, train), knob, n_episodes, seed=cfg.seed,
                                          keep_rollout=True)
        table = results["success"][knob][row]
        print(f"{knob:8s} {row:16s} {r['rate']:6.1%} [{r['ci95'][0]:.1%}, {r['ci95'][1]:.1%}] of {r['episodes']}"
              f"  (table: {table['rate']:.1%}, same: {np.isclose(r['rate'], table['rate'])})"
              f"  {time.perf_counter() - start:4.1f} s")

# %% [markdown]
# ## 4. How each policy fails
#
# `closed_loop` names the failure of every episode (the simulator's
# reasons, notebook 01): `insufficient_rotation` (stopped before the click
# completed), `near_breaking` / `wall_push` (rotated on into the far wall),
# `excessive_rotation`, `second_click` and `stuck` (fan), `slip` (the grasp
# slipped), `timeout` (the episode hit its step limit: a policy that never
# starts rotating, or never stops).

# %%
for knob in runs:
    control_figures.failure_reasons_figure(runs[knob], title=f"{knob}: closed-loop outcomes per policy "
                                           f"({runs[knob]['ours']['episodes']} episodes each)").show()

# %% [markdown]
# Where each policy stops, relative to the click (both from the simulator's
# ground truth, used only to score): below zero it stopped before the
# click had completed, far above zero it stopped late. A policy that stops
# before the click never feels it at all, so those episodes have no delay;
# the row titles count them, and the episodes that never stopped.

# %%
def episode_arrays(run):
    """Per-episode stop step, click step (-1: never) and rotation steps, from the kept rollouts."""
    cat = lambda key: np.concatenate([o[key] for o in run["rollouts"]])  # noqa: E731
    rotated = np.concatenate([(o["actions"] >= 1).sum(axis=1) for o in run["rollouts"]])
    return {"stop_step": cat("stop_step"), "click_step": cat("click_step"), "rotated": rotated,
            "success": run["success"]}


print(f"{'knob':8s} {'policy':16s} {'success':>8s} {'stopped before any click':>25s} {'never stopped':>14s} "
      f"{'never rotated':>14s}   stop - click on successes")
for knob in runs:
    per_episode = {row: episode_arrays(r) for row, r in runs[knob].items()}
    control_figures.stop_timing_figure(per_episode, title=f"{knob}: stop time minus click time, every episode").show()
    for row, e in per_episode.items():
        stop, click, ok = e["stop_step"], e["click_step"], e["success"]
        delay = (stop - click)[ok] * 0.05
        med = f"median {np.median(delay):+.2f} s" if ok.any() else "–"
        print(f"{knob:8s} {row:16s} {ok.mean():8.0%} {np.mean((stop >= 0) & (click < 0)):25.0%} "
              f"{np.mean(stop < 0):14.0%} {np.mean(e['rotated'] == 0):14.0%}   {med}")

# %% [markdown]
# ### Reading the failures
#
# The numbers above are this page's run. While writing the notebook we ran
# the full `haptic-click reproduce` (seed 0, 200 episodes per cell) and the
# `--quick` one; this is what they showed, and what we make of it.
#
# | success, % | chance | threshold | non-recurrent | LSTM | ours, no exploration | ours | paper: ours |
# |---|---|---|---|---|---|---|---|
# | stirrer | 28.0 | 63.0 | 65.0 | **76.5** | 16.5 | 68.5 | 80 |
# | speaker | 30.0 | 26.0 | 20.0 | 0.0 | 20.0 | **59.5** | 73.3 |
# | fan | 37.5 | 62.5 | 0.5 | **77.5** | 0.0 | 24.0 | 86.7 |
# | stirrer, `--quick` (100 episodes) | 33 | **65** | 25 | 19 | 23 | 21 | |
#
# * **Exploration is what makes ours work.** Without `D_explore` the
#   policy stops before any click in 82 %, 72 % and 100 % of the episodes
#   (stirrer, speaker, fan): notebook 04 shows its $Q(\text{stop}) -
#   Q(\text{rotate})$ already positive early in the rotation, because
#   nothing in the recorded transitions penalises stopping there.
# * **Ours stays below the paper on every knob, and far below on the fan**
#   (24 % against 87 %), where 62 % of its episodes stop before the click.
#   It also predicts the fan's frames worst of the learned models (Table I,
#   left: 1.9 at 5 steps, against 0.93 for the LSTM). Our reading, not
#   tested: its state holds the fan's long two-stage detent less well than
#   the stirrer's short click.
# * **The LSTM is the best policy on the stirrer and the fan, and fails
#   every speaker episode**, stopping before the click each time. The
#   speaker is the knob whose contact changes most from grasp to grasp (a
#   tapered knob the flat pads touch only at its thick end, notebook 01).
# * **On the speaker, only ours does clearly better than chance** (59.5 %
#   against 30 %; every other policy is at 26 % or below).
# * **The threshold detector**, with no learned state at all, is level
#   with ours on the stirrer (63.0 % [56.1, 69.4] against 68.5 %
#   [61.8, 74.5]: the intervals overlap), beats it on the fan (62.5 %
#   against 24 %), and with the `--quick` budget beats every learned
#   policy by some 40 points. The click is a sharp event (the snap-through
#   rings the fingertips for one to three frames), so "the first large
#   frame-to-frame change while rotating" is often the click; and the
#   threshold is tuned directly on the decision that matters. It stops
#   soonest after the click (median 0.05–0.10 s) because it reacts to the
#   transient itself. It fails where something else makes a transient as
#   large: on the speaker 73 % of its episodes stopped before any click.
# * **The non-recurrent policy** (five frames of memory) does well on the
#   stirrer (65 %) and stops before the click in 199 of 200 fan episodes.
# * **Chance** is close to the paper's chance (28 / 30 / 37.5 % against
#   32 / 38 / 29 %), as the simulator was calibrated to be.
# * **Timing (Table II).** On its successes ours stops 0.10, 0.14 and
#   0.26 s after the click on average, with far less spread than the
#   paper's robot (0.18 ± 0.62, 0.54 ± 1.47, −0.41 ± 0.34 s): simulated
#   clicks are cleaner than real ones.
# * **The learned policies need their full training.** With the
#   `--quick` budget (40 epochs instead of up to 150, 100 Q iterations
#   instead of 150) they fall below chance on the stirrer; the threshold
#   needs no training and does not change.
#
# No single representation wins on every knob here, and ours reaches the
# paper's success rate on none. What the reproduction does support is the
# point of Algorithm 1: with the same representation, exploration through
# the learned model turns a policy that stops too early into one that
# waits for the click.
#
# One diagnostic (not a row of the paper's table): let the nominal plan
# decide when to start rotating (`hold_steps` = the median hold of the
# training data), so that the Q-functions decide only when to stop.

# %%
for knob, train in trains.items():
    hold = plan_hold_steps(train)
    for row in ("ours_no_explore", "ours"):
        r = closed_loop(make_policy(knob, row, train, hold_steps=hold), knob, runs[knob][row]["episodes"],
                        seed=cfg.seed)
        print(f"{knob:8s} {row:16s} with the plan's hold ({hold} steps): {r['rate']:6.1%} "
              f"(greedy hold: {runs[knob][row]['rate']:6.1%}), failures {r['failures']}")

# %% [markdown]
# In the full run this moved ours a little (73.0, 62.0 and 31.0 % against
# 68.5, 59.5 and 24.0 %): what limits it is when to stop, not when to
# start.

# %% [markdown]
# ## 5. One episode, step by step
#
# **Policy stepper.** One fresh `KnobEnv` episode of the learned policy
# (the first of 20 episode seeds on which it succeeds, else seed 0): the
# Q-values that chose each phase, the phase it asked for and the one
# executed, and the knob angle with the click (ground truth, for the eye).
# Step with the buttons or the slider; pick another episode with the seed.
# Widgets need a running kernel: on the static docs page the figure below
# the app shows the whole episode.

# %%
ours = make_policy(KNOB, "ours", trains[KNOB])
seed = next((k for k in range(20) if episodes.policy_episode(KNOB, ours, seed=k)["success"]), 0)
stepper = PolicyStepper(KNOB, ours, seed=seed)
stepper

# %%
stepper.static_figure().show()
print(stepper.episode["outcome"], "| stop step", stepper.episode["stop_step"],
      "| click step", stepper.episode["click_step"])

# %% [markdown]
# The same episode seed under the threshold detector, which has no
# Q-values (only its phases are drawn):

# %%
PolicyStepper(KNOB, make_policy(KNOB, "threshold", trains[KNOB]), seed=seed).static_figure().show()
scratch.cleanup()
