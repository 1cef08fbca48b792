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
# plan with a random rotation), **timer** (the blind timer: the nominal plan
# with the one rotation duration that succeeded most often in the training
# sequences, `policy.fit_timer`; it reads no frame), **threshold** (stop at
# the first large change of the tactile frame during rotation, tuned on the
# training data), **non-recurrent** (Embed-to-Control style encoder of the
# last 5 frames + Q-learning), **LSTM** (DeepMPC-style recurrent predictor +
# Q-learning), **ours without exploration** and **ours** (the deep POMDP
# with the later-work helpers of notebook 04 + Algorithm 1), and
# **ours_paper** (the paper's model and Algorithm 1 as written: the plain
# ELBO, no helpers). Last, the **oracle** (`sim.ClickOracle`: stop
# k steps after the simulator's click, with the best k of 0–3): it reads the
# ground truth, so it is an upper bound, not a policy. The timer, the
# threshold and the oracle are rows of ours, not the paper's; the timer and
# the oracle bracket what touch can add (notebook 01, section 5).
#
# **What it needs.** Notebooks 02 and 04. The numbers come from
# `haptic-click reproduce` (all three knobs): if `runs/reproduce/results.json`
# exists (written by `haptic-click reproduce --out runs/reproduce`), it is
# loaded with its checkpoints; otherwise the `--quick` preset runs here for
# one knob and one seed (about two minutes of CPU). With the environment variable `CI` set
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
from haptic_click.control.closed_loop import closed_loop
from haptic_click.control.policy import LatentQPolicy, fit_timer, plan_hold_steps
from haptic_click.learn.qlearn import QConfig
from haptic_click.reproduce import (KNOBS, PAPER, ROWS, ReproduceConfig, aggregate, blind_policies, knob_data, load_policy,
                                    run_knob, tables_markdown)
from haptic_click.sim import ClickOracle
from haptic_click.learn.train import ELBOConfig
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
# it for each knob and each seed (the full run: seeds 0, 1 and 2, each with
# its own data, models and evaluation episodes: 800 successes and 800
# failures collected per knob and seed, four times `knobs-v2`)
# and writes `results.json` (every row's mean, spread and minimum across
# seeds, `reproduce.aggregate`) and `tables.md`.

# %%
def as_results(per_knob, cfg, seed, wall_time_s):
    """run_knob outputs of one seed -> the results.json layout that `tables_markdown` reads."""
    res = aggregate({seed: per_knob})
    res["seeds"] = {str(seed): {knob: {k: v for k, v in r.items() if k != "history"} for knob, r in per_knob.items()}}
    res["config"] = json.loads(json.dumps(dataclasses.asdict(cfg), default=str))
    res["versions"] = {"haptic_click": hc.__version__, "python": platform.python_version(),
                       "torch": torch.__version__, "numpy": np.__version__}
    res["wall_time_s"] = wall_time_s
    return res


def complete(path):
    """A results.json of this version: its seeds, and every closed-loop row (`ROWS`) for every knob."""
    if not path.exists():
        return False
    res = json.loads(path.read_text())
    return "seeds" in res["config"] and all(row in res["success"][knob] for knob in res["success"] for row in ROWS)


scratch = tempfile.TemporaryDirectory(prefix="hc_nb05_")  # checkpoints of a run made here (removed at the end)
if SMOKE:
    source = "a tiny smoke-test budget (the numbers mean nothing)"
    cfg = ReproduceConfig.preset(quick=True, knobs=("stirrer",), episodes=12, hidden_dim=32, data_episodes=None,
                                 elbo=ELBOConfig(epochs=1, patience=None), q=QConfig(iterations=2),
                                 q_paper=QConfig(iterations=2))
elif complete(RUN / "results.json"):
    source = f"{RUN / 'results.json'} (haptic-click reproduce)"
    results = json.loads((RUN / "results.json").read_text())
    cfg = ReproduceConfig.preset(quick=results["config"]["quick"], seeds=tuple(results["config"]["seeds"]),
                                 knobs=tuple(results["config"]["knobs"]), episodes=results["config"]["episodes"],
                                 val_fraction=results["config"]["val_fraction"],
                                 data_episodes=results["config"]["data_episodes"])
    run_dir = RUN
else:
    source = "the --quick preset, run here for the stirrer"
    if (RUN / "results.json").exists():
        source += f" ({RUN / 'results.json'} is from an older version, without all of {ROWS} or its seeds)"
    cfg = ReproduceConfig.preset(quick=True, knobs=("stirrer",))
if SMOKE or not complete(RUN / "results.json"):
    start = time.perf_counter()
    run_dir = Path(scratch.name)
    per_knob = {k: run_knob(k, cfg, run_dir / f"seed_{cfg.seeds[0]}", seed=cfg.seeds[0], progress=False)
                for k in cfg.knobs}
    results = as_results(per_knob, cfg, cfg.seeds[0], time.perf_counter() - start)
KNOB = cfg.knobs[0]  # the knob of the policy stepper (section 5)
SEED = cfg.seeds[0]  # the seed whose policies sections 3-5 rebuild
print(f"results from {source}: knobs {list(results['success'])}, seeds {list(cfg.seeds)}, "
      f"{cfg.episodes} evaluation episodes per cell and seed, {results['wall_time_s']:.0f} s")

# %% [markdown]
# ## 2. Tables I and II, beside the paper
#
# `tables_markdown` writes the same tables as `tables.md`. Two caveats when
# comparing with the paper. The prediction errors are in this simulator's
# normalised units, not the paper's (compare how they grow with the
# horizon, not their size). The paper ran at least 15 real episodes per
# knob; here each cell has 100 or more simulated ones per seed, hence the
# Wilson intervals (with several seeds, of all their episodes pooled).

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
# The table's closed-loop rows of the first seed, run again here so that we
# can look inside them. For each knob of the results the learned policies
# are rebuilt from that seed's checkpoints (`seed_<s>/<knob>/`, through
# `reproduce.load_policy`, which restores each one as it was evaluated), the
# threshold and the timer are fitted again on the same training split (the
# oracle keeps the seed's k and the timer's hold), and `closed_loop` runs
# each one on the same evaluation episodes, as a batch (one batched
# simulator, one batched policy step for all running episodes).
# Everything is seeded, so the rates must be that seed's rates in the table.
# `keep_rollout=True` keeps the episodes, with the simulator's ground truth,
# to see where each policy stops.
#
# As in `reproduce`, every learned row but `ours_paper` holds for the
# recorded plans' median hold (`plan_hold_steps`) and its Q decides only when
# to stop; `ours_paper` chooses every phase greedily on its Q, including when
# to start rotating (`hold_steps=None`).

# %%
def training_split(knob):
    return knob_data(knob, cfg, SEED)[0]  # reproduce's step 0: the rows were fitted on this split


def seed_result(knob):
    """The `run_knob` result of seed `SEED` (its own rates, the oracle's k)."""
    return results["seeds"][str(SEED)][knob]


def make_policy(knob, row, train):
    """A fresh policy of a table row (the chance controller's random plans restart from its seed)."""
    if row in ("chance", "threshold", "timer"):
        return blind_policies(train, knob, SEED)[row]  # reproduce's own step
    if row == "oracle":  # reads the simulator's click: an upper bound, not a policy
        return ClickOracle(seed_result(knob)["success"]["oracle"]["k"], hold=int(fit_timer(train).hold))
    return load_policy(run_dir, knob, row, seed=SEED)  # the learned rows, as evaluated


trains = {knob: training_split(knob) for knob in results["success"]}
runs = {}  # knob -> row -> closed_loop result
for knob, train in trains.items():
    runs[knob] = {}
    for row in ROWS:
        start = time.perf_counter()
        r = runs[knob][row] = closed_loop(make_policy(knob, row, train), knob, cfg.episodes, seed=SEED,
                                          keep_rollout=True)
        table = seed_result(knob)["success"][row]
        print(f"{knob:8s} {row:16s} {r['rate']:6.1%} [{r['ci95'][0]:.1%}, {r['ci95'][1]:.1%}] of {r['episodes']}"
              f"  (seed {SEED} in the table: {table['rate']:.1%}, same: {np.isclose(r['rate'], table['rate'])})"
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
# The numbers above are this page's run (in smoke mode they mean nothing);
# the full `haptic-click reproduce` is on the docs' Results
# page. What to read them against:
#
# * **The timer and the oracle bracket the task.** The timer is what a
#   stopwatch achieves, the oracle what a perfect sense of the click
#   achieves. In this simulator the click comes at a different wrist time in
#   every episode (the knob's rest position and the wrist's speed vary,
#   notebook 01, section 5), so no stopwatch does well: the dataset's
#   datasheet (`datasets/knobs-v2/README.md`, 400 fresh episodes per knob)
#   measured the best blind timer at 42.8 / 43.8 / 41.5 % (stirrer /
#   speaker / fan; its plan chosen on those very episodes, so optimistic: the
#   timer here is fitted on the training sequences only), and the oracle at
#   100 / 100 / 99.5 %. A learned policy at or below the timer has learned
#   nothing a stopwatch does not know; the gap to the oracle is what is left.
# * **Chance** is the paper's chance controller (datasheet: 29.2 / 28.2 /
#   34.2 %; the paper's robot: 32 / 38 / 29 %).
# * **The threshold detector** is the simplest use of touch, with no learned
#   state: "the first large frame-to-frame change while rotating". The click
#   is a sharp event (the snap-through rings the fingertips, notebook 01), so
#   that change is often the click. It fails where something else makes as
#   large a transient first (it then stops before the click:
#   `insufficient_rotation`), and on the fan, where stopping right at the
#   click leaves the knob short of its 45° well (`stuck`). The datasheet
#   measured it at 78.5 / 52.2 / 60.0 % (tuned on the whole dataset; here on
#   the training split).
# * **Exploration.** Compare `ours_no_explore` with `ours` in the column
#   "stopped before any click": without `D_explore` nothing in the recorded
#   transitions penalises stopping mid-rotation (notebook 04, section 6).
# * **The paper's recipe against ours.** `ours_paper` is the paper's model
#   and Algorithm 1 as written; `ours` adds the later-work helpers of
#   notebook 04 and the plan's hold. The gap between the two rows is what
#   those changes buy on this simulator.
# * **Seeds.** With several seeds the table gives each row's mean, spread and
#   worst seed: a difference between two rows smaller than their spread
#   across seeds is not one to read much into.
# * **Stop timing (Table II).** The paper's robot stopped 0.18 ± 0.62,
#   0.54 ± 1.47 and −0.41 ± 0.34 s after the click (stirrer, speaker, fan).
#   The oracle's row is the timing of a stop a fixed k steps after the click.
# * **Training budget.** The `--quick` preset trains every representation for
#   half the full run's gradient steps and runs 50 Q iterations instead of
#   150, on 500 evaluation episodes instead of 1000: learned rows from a
#   quick run say less than those of the full one; the timer, the threshold
#   and the oracle need no learned state and do not depend on the budget.
#
# One diagnostic (not a row of the table): the same Q-functions with the
# other choice of when to start rotating. A policy evaluated with the plan's
# hold (`hold_steps` = the median hold of the training data) lets its Q
# choose every phase here (`hold_steps=None`), and the other way round.

# %%
def hold_label(h):
    return "greedy hold" if h is None else f"the plan's hold ({h} steps)"


for knob, train in trains.items():
    for row in ("ours_no_explore", "ours", "ours_paper"):
        p = make_policy(knob, row, train)
        other = plan_hold_steps(train) if p.hold_steps is None else None
        r = closed_loop(LatentQPolicy(p.model, p.q, name=row, hold_steps=other), knob, cfg.episodes, seed=SEED)
        print(f"{knob:8s} {row:16s} with {hold_label(other)}: {r['rate']:6.1%} "
              f"(with {hold_label(p.hold_steps)}: {runs[knob][row]['rate']:6.1%}), failures {r['failures']}")

# %% [markdown]
# If the two rates are close, what limits the learned policy is when to
# stop, not when to start.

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
# A saved notebook reopened shows "Error displaying widget: model not found"
# in the app's cell until the cell is run again (the widgets live in the kernel).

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
