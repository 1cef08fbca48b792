"""The rows of the paper's tables, `aggregate` over seeds and `tables_markdown` beside the paper's numbers."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from .. import sim
from ..sim.stats import wilson_interval

KNOBS = sim.KNOB_NAMES
ROWS = ("chance", "timer", "threshold", "non_recurrent", "lstm", "ours_paper", "ours_no_explore", "ours", "oracle")
"""Closed-loop rows: blind baselines first, the learned rows, then the oracle (an upper bound)."""
PROBED = ("ours", "ours_paper", "lstm", "non_recurrent", "last_frame")
"""Representations whose "clicked yet" probe is reported (`last_frame`: the raw frame)."""
PAPER = {
    "prediction": {
        "ours": (0.72, 0.79, 0.78),
        "lstm": (0.33, 1.01, 1.76),
        "non_recurrent": (1.39, 5.0e5, 3.2e7),
        "chance": (6.68, 6.68, 6.68),
    },
    "success": {"chance": (32.0, 38.0, 29.0), "ours": (80.0, 73.3, 86.7)},
    "timing": {"stirrer": (0.18, 0.62), "speaker": (0.54, 1.47), "fan": (-0.41, 0.34)},
}
"""The paper's numbers (Table I left in its own units; success in %; Table II in s)."""


def _pooled_timing(parts: list[dict]) -> dict[str, Any]:
    """Mean and std of the stop delay over the successes of all seeds (exact pooling)."""
    parts = [p for p in parts if p["n"]]
    n = sum(p["n"] for p in parts)
    if not n:
        return {"mean_s": None, "std_s": None, "n": 0}
    mean = sum(p["n"] * p["mean_s"] for p in parts) / n
    var = sum(p["n"] * (p["std_s"] ** 2 + (p["mean_s"] - mean) ** 2) for p in parts) / n
    return {"mean_s": mean, "std_s": float(np.sqrt(var)), "n": n}


def aggregate(per_seed: dict[int, dict[str, dict[str, Any]]]) -> dict[str, Any]:
    """Across seeds: success mean / std / min with a pooled Wilson interval, pooled timing,
    mean prediction errors (and their std across seeds), mean probes.

    Args:
        per_seed: seed -> knob -> the result of `run_knob`.
    """
    seeds = sorted(per_seed)
    knobs = list(per_seed[seeds[0]])
    out: dict[str, Any] = {
        "prediction": {},
        "prediction_seed_std": {},
        "success": {},
        "timing": {},
        "timing_by_row": {},
        "probe": {},
    }
    for knob in knobs:
        runs = [per_seed[s][knob] for s in seeds]
        out["prediction"][knob], out["prediction_seed_std"][knob] = {}, {}
        for m in runs[0]["prediction"]:
            hs = runs[0]["prediction"][m]
            out["prediction"][knob][m] = {
                h: [float(np.mean([r["prediction"][m][h][i] for r in runs])) for i in (0, 1)] for h in hs
            }
            out["prediction_seed_std"][knob][m] = {
                h: float(np.std([r["prediction"][m][h][0] for r in runs])) for h in hs
            }
        out["success"][knob], out["timing_by_row"][knob] = {}, {}
        for row in ROWS:
            cells = [r["success"][row] for r in runs]
            rates = [c["rate"] for c in cells]
            k = sum(round(c["rate"] * c["episodes"]) for c in cells)
            n = sum(c["episodes"] for c in cells)
            fails: dict[str, int] = {}
            for c in cells:
                for reason, v in c["failures"].items():
                    fails[reason] = fails.get(reason, 0) + v
            out["success"][knob][row] = {
                "rate": float(np.mean(rates)),
                "rate_std": float(np.std(rates)),
                "rate_min": float(np.min(rates)),
                "rates": rates,
                "ci95": list(wilson_interval(k, n)),
                "episodes": n,
                "failures": dict(sorted(fails.items(), key=lambda kv: -kv[1])),
            }
            if "k" in cells[0]:  # the oracle's delay, per seed
                out["success"][knob][row]["k"] = [c["k"] for c in cells]
            out["timing_by_row"][knob][row] = _pooled_timing([r["timing"][row] for r in runs])
        out["timing"][knob] = out["timing_by_row"][knob]["ours"]
        out["probe"][knob] = {m: float(np.mean([r["probe"][m] for r in runs])) for m in runs[0]["probe"]}
    return out


def _fmt(x, pct=False):
    if x is None:
        return "–"
    return f"{100 * x:.1f}" if pct else (f"{x:.3g}" if abs(x) < 1e4 else f"{x:.1e}")


def tables_markdown(results: dict[str, Any]) -> str:
    """Tables I and II (mean across seeds, with the spread) beside the paper's numbers, the probe,
    failure reasons, the configuration and versions."""
    knobs = list(results["prediction"])
    seeds = list(results["config"]["seeds"])
    multi = len(seeds) > 1
    lines = [
        "# Reproduction of Tables I and II",
        "",
        f"Wall time: {results['wall_time_s']:.0f} s{_cpu_note(results)}. Seeds {', '.join(map(str, seeds))} "
        f"(each: new data, models and evaluation episodes), quick={results['config']['quick']}.",
        "",
        "## Table I (left): multi-step haptic prediction error (L2 over 44 values, held-out sequences)",
        "",
        "Mean ± std over held-out steps"
        + (" (averaged over seeds; ± across seeds in brackets)" if multi else "")
        + ". `last_frame` repeats o_t (persistence); `chance` draws a random training frame.",
        "",
        "| knob | model | 1 step | 5 steps | 10 steps | paper 1 / 5 / 10 |",
        "|---|---|---|---|---|---|",
    ]
    for knob in knobs:
        for m, v in results["prediction"][knob].items():
            p = PAPER["prediction"].get(m, (None,) * 3)
            spread = results.get("prediction_seed_std", {}).get(knob, {}).get(m, {})
            cells = [
                f"{_fmt(v[h][0])} ± {_fmt(v[h][1])}" + (f" [{_fmt(spread[h])}]" if multi and h in spread else "")
                for h in ("1", "5", "10")
            ]
            lines.append(f"| {knob} | {m} | " + " | ".join(cells) + " | " + " / ".join(_fmt(x) for x in p) + " |")
    lines += [
        "",
        "The paper's units differ (its own normalisation); compare the shapes across horizons.",
        "",
        "## Table I (right): closed-loop success rate, %",
        "",
        (
            "Mean ± std across seeds, (minimum seed), [95 % Wilson interval of all episodes pooled]. "
            if multi
            else "[95 % Wilson interval]. "
        )
        + "Blind rows first (`chance`, `timer`: the best fixed plan tuned on the training split); "
        "`oracle` stops k steps after the simulator's click: an upper bound, not a policy.",
        "",
        "| row | " + " | ".join(knobs) + " | paper (" + " / ".join(KNOBS) + ") |",
        "|---|" + "---|" * len(knobs) + "---|",
    ]
    for row in ROWS:
        cells = []
        for knob in knobs:
            s = results["success"][knob][row]
            lo, hi = s["ci95"]
            if multi:
                cells.append(
                    f"{_fmt(s['rate'], True)} ± {_fmt(s['rate_std'], True)} ({_fmt(s['rate_min'], True)}) "
                    f"[{_fmt(lo, True)}, {_fmt(hi, True)}]"
                )
            else:
                cells.append(f"{_fmt(s['rate'], True)} [{_fmt(lo, True)}, {_fmt(hi, True)}] (n={s['episodes']})")
        paper = " / ".join(_fmt(x) for x in PAPER["success"].get(row, (None,) * 3))
        lines.append(f"| {row} | " + " | ".join(cells) + f" | {paper} |")
    if multi:
        lines += ["", "Per seed (%):", "", "| row | " + " | ".join(knobs) + " |", "|---|" + "---|" * len(knobs)]
        for row in ROWS:
            per_seed = (" / ".join(_fmt(r, True) for r in results["success"][k][row]["rates"]) for k in knobs)
            lines.append(f"| {row} | " + " | ".join(per_seed) + " |")
    lines += [
        "",
        "## Table II: stop time minus click time on successes, s (mean ± std, all seeds pooled)",
        "",
        "| row | " + " | ".join(knobs) + " |",
        "|---|" + "---|" * len(knobs),
    ]
    for row in ROWS:
        cells = []
        for knob in knobs:
            t = results["timing_by_row"][knob][row]
            cells.append("–" if t["mean_s"] is None else f"{t['mean_s']:.2f} ± {t['std_s']:.2f} (n={t['n']})")
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    lines.append(
        "| paper (ours) | " + " | ".join(f"{m:.2f} ± {s:.2f}" for m, s in (PAPER["timing"][k] for k in knobs)) + " |"
    )
    lines += [
        "",
        "## Does the state keep the click? (linear probe, held-out rotating frames)",
        "",
        'Accuracy of a logistic-regression probe of "clicked yet" (labels from the simulator, for '
        "evaluation only) from each representation's state; `last_frame` probes the raw frame.",
        "",
        "| knob | " + " | ".join(PROBED) + " |",
        "|---|" + "---|" * len(PROBED),
    ]
    for knob in knobs:
        lines.append(f"| {knob} | " + " | ".join(f"{results['probe'][knob][m]:.3f}" for m in PROBED) + " |")
    lines += ["", "## Failure reasons (closed loop, all seeds)", "", "| knob | row | failures |", "|---|---|---|"]
    for knob in knobs:
        for row in ROWS:
            f = results["success"][knob][row]["failures"]
            lines.append(f"| {knob} | {row} | " + (", ".join(f"{k} {v}" for k, v in f.items()) or "none") + " |")
    lines += [
        "",
        "## Configuration",
        "",
        "```json",
        json.dumps(results["config"], indent=1, default=str),
        "```",
        "",
        "## Versions",
        "",
        "```json",
        json.dumps(results["versions"], indent=1),
        "```",
        "",
    ]
    return "\n".join(lines)


def _cpu_note(results: dict) -> str:
    """`` (the tasks' CPU: N s, of which training the representations M s)`` from ``task_cpu_s``
    (empty for results of earlier versions, which have none)."""
    cpu = results.get("task_cpu_s")
    if not cpu:
        return ""
    train = sum(v for k, v in cpu.items() if k.split("/")[2] == "train")
    return f" (the tasks' CPU: {sum(cpu.values()):.0f} s, of which training the representations {train:.0f} s)"
