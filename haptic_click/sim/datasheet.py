"""The datasheet of a standard dataset: recipe, schema, statistics, calibration, physics."""
from __future__ import annotations

import dataclasses
from collections import Counter

import numpy as np

from ..data import HapticDataset
from ..stats import wilson_interval
from .batch import BatchSim
from .collect import rollout
from .controller import ChanceController
from .knobs import get_knob
from .seeding import episode_seeds

PAPER_CHANCE = {"stirrer": 0.32, "speaker": 0.38, "fan": 0.29}


def calibrate(knob: str, n_episodes: int = 600, seed: int = 0) -> dict:
    """Chance controller success over `n_episodes` evaluation-stream episodes.

    Returns:
        dict with rate, ci95, episodes, failures (reason -> count).
    """
    spec = get_knob(knob)
    sim = BatchSim(spec, episode_seeds(seed, "evaluate", 0, n_episodes))
    out = rollout(sim, ChanceController(spec, episode_seeds(seed, "controller", 10**6, 10**6 + 1)[0]))
    k = int(out["success"].sum())
    fails = Counter(f for f in out["failure"] if f)
    return {"rate": k / n_episodes, "ci95": wilson_interval(k, n_episodes), "episodes": n_episodes,
            "failures": dict(fails.most_common())}


def click_dissimilarity(ds: HapticDataset) -> float:
    """Mean cosine distance between the click signatures of two episodes.

    The signature is the change of the frame across the click (o_{c+1} - o_{c-2});
    0 means every click looks alike, 1 means unrelated.
    """
    rows = [ds.obs[i, min(c + 1, ds.lengths[i] - 1)] - ds.obs[i, max(c - 2, 0)]
            for i, c in enumerate(ds.truth["click_step"]) if c > 0]
    f = np.stack(rows)
    f = f / np.maximum(np.linalg.norm(f, axis=1, keepdims=True), 1e-9)
    cos = f @ f.T
    return float((1.0 - cos[np.triu_indices(len(f), 1)]).mean())


def datasheet(name: str, recipe: dict, datasets: dict[str, HapticDataset], files: dict[str, str]) -> str:
    """Markdown datasheet of a standard dataset."""
    lines = [f"# {name}", "",
             "Tactile episodes of a PR2-style gripper turning three knobs until they click, "
             "recorded with the paper's chance controller in the `haptic_click` simulator.", "",
             "## How it was made", "", "```", f"haptic-click simulate --standard {name} --out datasets/{name} --force",
             "```", "", f"Recipe: `{recipe}` (per knob: `hc.sim.collect(knob, n_success, n_failure, seed, batch_size)`). "
             "Regenerating reproduces the files byte for byte (see `manifest.json`).", "",
             "## Schema (`HapticDataset`, `.npz`, `allow_pickle=False`)", "",
             "| field | dtype | shape | meaning |", "|---|---|---|---|",
             "| obs | float32 | [N, T, 44] | normalised tactile frames o_t in [-1, 1] (cells 0-21 finger 1, 22-43 finger 2) |",
             "| actions | int64 | [N, T] | executed phase a_t: 0 hold, 1 rotate, 2 stop (row 0: the reset frame, a_0 = 0) |",
             "| rewards | int8 | [N, T] | expert label r_t: +1 success window, -1 failure, 0 otherwise |",
             "| lengths | int64 | [N] | valid steps; later rows are padding |",
             "| success | bool | [N] | episode outcome |",
             "| truth/knob_angle, gripper_angle, contact_torque | float32 | [N, T] | ground truth (rad, rad, N·m); never for models |",
             "| truth/click, slip, wall | bool | [N, T] | click event, slipping, wall contact in that step |",
             "| truth/click_step, stop_step, direction, episode | int64 | [N] | step of the click (-1 none), first stop step, turning direction, episode index |",
             "| truth/failure | str | [N] | failure reason ('' for success) |",
             "| meta | JSON | | knob, seed, episodes run, controller, command |", "",
             "## Statistics", "", "| knob | episodes | successes | length min/mean/max | episodes run | click dissimilarity |",
             "|---|---|---|---|---|---|"]
    for knob, ds in datasets.items():
        L = ds.lengths
        lines.append(f"| {knob} | {len(ds)} | {int(ds.success.sum())} | {L.min()}/{L.mean():.1f}/{L.max()} | "
                     f"{ds.meta['episodes_run']} | {click_dissimilarity(ds):.3f} |")
    lines += ["", "Click dissimilarity: mean cosine distance between the click signatures (o_{c+1} - o_{c-2}) "
              "of two episodes of the knob (0: all clicks alike; 1: unrelated).", "",
              "## Calibration: the chance controller (600 fresh episodes per knob)", "",
              "| knob | success | 95 % CI | paper | failure reasons |", "|---|---|---|---|---|"]
    for knob in datasets:
        c = calibrate(knob)
        lo, hi = c["ci95"]
        lines.append(f"| {knob} | {c['rate']:.1%} | [{lo:.1%}, {hi:.1%}] | {PAPER_CHANCE[knob]:.0%} | "
                     + ", ".join(f"{k} {v}" for k, v in c["failures"].items()) + " |")
    lines += ["", "## Physics parameters (nominal; each episode varies them, see `haptic_click/sim/`)", ""]
    for knob in datasets:
        spec = dataclasses.asdict(get_knob(knob))
        lines.append(f"- **{knob}**: " + ", ".join(f"{k}={v}" for k, v in spec.items() if k != "name"))
    lines += ["- per episode (all knobs): finger coupling k_s ~ U(1, 5) N·m/rad, wall stiffness ~ U(10, 50) "
              "N·m/rad, fingertip ringing 8-20 Hz with damping ratio 0.1-0.3, axis offset 0-1 mm, "
              "pad shear 0.3-0.5 mm/N, cover blur sigma 1.8-2.4 mm; physics at 1 kHz, control at 20 Hz",
              "- sensor: gain spread +-15 %, white noise 5-15 counts, baseline walk 1-3 counts/sqrt(s), "
              "creep 2-5 % (tau 1-10 s), hysteresis 2-5 %, saturation at 30 psi, 16-bit integer counts, "
              "35 Hz zero-order hold read at 20 Hz; normalisation: offset at grasp, hold within 0.05, clip [-1, 1]",
              "", "## Files", "", "| file | sha256 |", "|---|---|"]
    lines += [f"| {f} | `{h}` |" for f, h in files.items()]
    return "\n".join(lines) + "\n"
