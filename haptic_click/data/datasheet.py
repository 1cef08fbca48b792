"""The datasheet of a standard dataset: recipe, schema, statistics, calibration, physics."""

from __future__ import annotations

import dataclasses

import numpy as np

from .dataset import HapticDataset
from ..sim.knobs import get_knob

PAPER_CHANCE = {"stirrer": 0.32, "speaker": 0.38, "fan": 0.29}


def click_dissimilarity(ds: HapticDataset) -> float:
    """Mean cosine distance between the click signatures of two episodes.

    The signature is the change of the frame across the click (o_{c+1} - o_{c-2});
    0 means every click looks alike, 1 means unrelated.
    """
    rows = [
        ds.obs[i, min(c + 1, ds.lengths[i] - 1)] - ds.obs[i, max(c - 2, 0)]
        for i, c in enumerate(ds.truth["click_step"])
        if c > 0
    ]
    f = np.stack(rows)
    f = f / np.maximum(np.linalg.norm(f, axis=1, keepdims=True), 1e-9)
    cos = f @ f.T
    return float((1.0 - cos[np.triu_indices(len(f), 1)]).mean())


def _rate(row: dict) -> str:
    lo, hi = row["ci95"]
    return f"{row['rate']:.1%} [{lo:.1%}, {hi:.1%}]"


def calibration_lines(calibration: dict[str, dict]) -> list[str]:
    """Markdown table of `calibration_table` results (plus a `threshold` row if present), per knob."""
    n = next(iter(calibration.values()))["timer"]["episodes"]
    lines = [
        f"## Calibration: does the task need touch? ({n} fresh episodes per knob)",
        "",
        "| knob | best blind timer (plan) | click oracle (best k) | oracle k = 0 / 1 / 2 / 3 | chance | paper chance "
        "| threshold detector |",
        "|---|---|---|---|---|---|---|",
    ]
    for knob, c in calibration.items():
        t, o = c["timer"], c["oracle"]
        by_k = " / ".join(f"{v:.1%}" for v in o["by_k"].values())
        thr = _rate(c["threshold"]) if "threshold" in c else "–"
        lines.append(
            f"| {knob} | {_rate(t)} (hold {t['plan'][0]}, rotate {t['plan'][1]}) | {_rate(o)} (k={o['k']}) "
            f"| {by_k} | {_rate(c['chance'])} | {PAPER_CHANCE.get(knob, float('nan')):.0%} | {thr} |"
        )
    lines += [
        "",
        "The **best blind timer** is the best fixed plan (hold h in {5, 9, 13}, rotate r in 2...80 "
        "steps, stop) chosen on these very episodes, so it is optimistic; a task it wins needs no touch. "
        "The **click oracle** stops k steps after the simulator's click (it reads the ground truth): "
        "what a perfect touch policy can reach. **Chance** is the paper's data-collection controller. "
        "The **threshold detector** (stop at the first large frame-to-frame change, tuned on this "
        "dataset) is reported, never tuned against. Targets: timer <= 50 %, oracle >= 98 %, "
        "chance 25-40 %. Regenerate with `python bench/calibrate_sim.py`.",
        "",
        "Failure reasons:",
        "",
    ]
    for knob, c in calibration.items():
        for row in ("timer", "oracle", "chance", "threshold"):
            if row in c:
                f = ", ".join(f"{k} {v}" for k, v in c[row]["failures"].items()) or "none"
                lines.append(f"- {knob}, {row}: {f}")
    return lines + [""]


VARIATION = [
    "- **rest position** (`truth/free_travel_deg`): the knob rests anywhere in its free travel before the "
    "mechanism starts, uniform per episode (stirrer and speaker 0-40 deg before the click's rise: the knob "
    "is left wherever the last turn released it in its free play; fan 0-100 deg in the wide OFF dwell before "
    "the first detent, where no detent torque acts and shaft friction holds the knob). The robot does not "
    "know it, so the click comes at a different wrist time in every episode: this is what defeats a "
    "stopwatch.",
    "- **wrist speed** (`truth/speed_dps`): the delivered rotation speed is the plan's nominal speed "
    "+-25 % per episode (the arm's velocity loop under the knob's load); the policy sees only its phases.",
    "- **pad compliance** (`truth/k_s`): the finger-knob coupling stiffens with the grasp force, "
    "k_s = (0.15-0.35 N·m/rad per N) x N, so the knob lags the wrist by tau / k_s: more for a stiff click "
    "and a light grasp (0.3-1.8 deg at the click's peak).",
    "- unchanged from knobs-v1: the click's angle, width, peak and snap (+-15 %, speaker +-25 %), the far "
    "wall's distance (+-20 %), the start side (switches), grasp force, friction, wall stiffness, ringing, "
    "axis offset, contact patch, cover blur and the sensor chain.",
]
"""Per-episode sources of variation that move the click in wrist time (datasheet text)."""


def datasheet(
    name: str,
    recipe: dict,
    datasets: dict[str, HapticDataset],
    files: dict[str, str],
    calibration: dict[str, dict] | None = None,
) -> str:
    """Markdown datasheet of a standard dataset.

    Args:
        name: dataset name.
        recipe: its `collect` recipe.
        datasets: knob -> dataset.
        files: file name -> sha256.
        calibration: knob -> `calibration_table` result (with an optional `threshold`
            row); None leaves the calibration section out.
    """
    lines = [
        f"# {name}",
        "",
        "Tactile episodes of a PR2-style gripper turning three knobs until they click, "
        "recorded with the paper's chance controller in the `haptic_click` simulator.",
        "",
        "## How it was made",
        "",
        "```",
        f"haptic-click simulate --standard {name} --out datasets/{name} --force",
        "```",
        "",
        f"Recipe: `{recipe}` (per knob: `hc.collect(knob, n_success, n_failure, seed, batch_size)`). "
        "Regenerating reproduces the files byte for byte (see `manifest.json`).",
        "",
        "## Schema (`HapticDataset`, `.npz`, `allow_pickle=False`)",
        "",
        "| field | dtype | shape | meaning |",
        "|---|---|---|---|",
        "| obs | float32 | [N, T, 44] | normalised tactile frames o_t in [-1, 1] (cells 0-21 finger 1, 22-43 finger 2) |",
        "| actions | int64 | [N, T] | executed phase a_t: 0 hold, 1 rotate, 2 stop (row 0: the reset frame, a_0 = 0) |",
        "| rewards | int8 | [N, T] | expert label r_t: +1 success window, -1 failure, 0 otherwise |",
        "| lengths | int64 | [N] | valid steps; later rows are padding |",
        "| success | bool | [N] | episode outcome |",
        "| truth/knob_angle, gripper_angle, contact_torque | float32 | [N, T] | ground truth (rad, rad, N·m); never for models |",
        "| truth/click, slip, wall | bool | [N, T] | click event, slipping, wall contact in that step |",
        "| truth/click_step, stop_step, direction, episode | int64 | [N] | step of the click (-1 none), first stop step, turning direction, episode index |",
        "| truth/free_travel_deg, speed_dps, k_s | float32 | [N] | rest position before the mechanism (deg), wrist speed (deg/s), pad coupling (N·m/rad) |",
        "| truth/failure | str | [N] | failure reason ('' for success) |",
        "| meta | JSON | | knob, seed, episodes run, controller, command |",
        "",
        "## Statistics",
        "",
        "| knob | episodes | successes | length min/mean/max | episodes run | click dissimilarity |",
        "|---|---|---|---|---|---|",
    ]
    for knob, ds in datasets.items():
        L = ds.lengths
        lines.append(
            f"| {knob} | {len(ds)} | {int(ds.success.sum())} | {L.min()}/{L.mean():.1f}/{L.max()} | "
            f"{ds.meta['episodes_run']} | {click_dissimilarity(ds):.3f} |"
        )
    lines += [
        "",
        "Click dissimilarity: mean cosine distance between the click signatures (o_{c+1} - o_{c-2}) "
        "of two episodes of the knob (0: all clicks alike; 1: unrelated).",
        "",
        "",
    ]
    if calibration is not None:
        lines += calibration_lines(calibration)
    else:
        lines += [
            "## Calibration",
            "",
            "Not computed for this copy; the repository's datasheet has it "
            "(`haptic-click simulate --standard NAME` computes it).",
            "",
        ]
    lines += ["## What moves the click in wrist time", ""] + VARIATION
    lines += ["", "## Physics parameters (nominal; each episode varies them, see `haptic_click/sim/`)", ""]
    for knob in datasets:
        spec = dataclasses.asdict(get_knob(knob))
        lines.append(f"- **{knob}**: " + ", ".join(f"{k}={v}" for k, v in spec.items() if k != "name"))
    lines += [
        "- per episode (all knobs): finger coupling k_s = U(0.15, 0.35) x grasp force N·m/rad, wall stiffness ~ U(10, 50) "
        "N·m/rad, fingertip ringing 8-20 Hz with damping ratio 0.1-0.3, axis offset 0-1 mm, "
        "pad shear 0.3-0.5 mm/N, cover blur sigma 1.8-2.4 mm; physics at 1 kHz, control at 20 Hz",
        "- sensor: gain spread +-15 %, white noise 5-15 counts, baseline walk 1-3 counts/sqrt(s), "
        "creep 2-5 % (tau 1-10 s), hysteresis 2-5 %, saturation at 30 psi, 16-bit integer counts, "
        "35 Hz zero-order hold read at 20 Hz; normalisation: offset at grasp, hold within 0.05, clip [-1, 1]",
        "",
        "## Files",
        "",
        "| file | sha256 |",
        "|---|---|",
    ]
    lines += [f"| {f} | `{h}` |" for f, h in files.items()]
    return "\n".join(lines) + "\n"
