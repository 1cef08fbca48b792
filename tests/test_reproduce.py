"""`reproduce` across seeds: aggregation of per-seed results, the tables, the seed list of the CLI."""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np
import pytest

from haptic_click import cli
from haptic_click.reproduce import PROBED, ROWS, ReproduceConfig, aggregate, tables_markdown
from haptic_click.sim.stats import wilson_interval


def fake_run(rate: float, n: int, delay: float, pred: float) -> dict:
    k = round(rate * n)
    return {
        "prediction": {m: {h: [pred * int(h), 0.1] for h in ("1", "5", "10")} for m in ("ours", "last_frame")},
        "success": {
            row: {
                "rate": k / n,
                "ci95": list(wilson_interval(k, n)),
                "episodes": n,
                "failures": {"slip": n - k} if k < n else {},
            }
            for row in ROWS
        },
        "timing": {row: {"mean_s": delay if k else None, "std_s": 0.0 if k else None, "n": k} for row in ROWS},
        "probe": {m: rate for m in PROBED},
    }


def test_aggregate_pools_seeds_exactly():
    per_seed = {0: {"fan": fake_run(0.5, 100, 0.1, 1.0)}, 1: {"fan": fake_run(0.9, 100, 0.3, 2.0)}}
    agg = aggregate(per_seed)
    s = agg["success"]["fan"]["ours"]
    assert s["rate"] == pytest.approx(0.7) and s["rate_min"] == pytest.approx(0.5)
    assert s["rate_std"] == pytest.approx(0.2) and s["rates"] == [0.5, 0.9] and s["episodes"] == 200
    assert s["ci95"] == pytest.approx(list(wilson_interval(140, 200)))
    assert s["failures"] == {"slip": 60}
    t = agg["timing"]["fan"]  # 50 successes at 0.1 s and 90 at 0.3 s, no spread within a seed
    mean = (50 * 0.1 + 90 * 0.3) / 140
    assert t["n"] == 140 and t["mean_s"] == pytest.approx(mean)
    assert t["std_s"] == pytest.approx(math.sqrt((50 * (0.1 - mean) ** 2 + 90 * (0.3 - mean) ** 2) / 140))
    assert agg["prediction"]["fan"]["ours"]["5"] == pytest.approx([7.5, 0.1])
    assert agg["prediction_seed_std"]["fan"]["ours"]["1"] == pytest.approx(0.5)
    assert agg["probe"]["fan"]["lstm"] == pytest.approx(0.7)


def test_tables_show_the_spread_and_every_seed():
    per_seed = {0: {"fan": fake_run(0.5, 100, 0.1, 1.0)}, 1: {"fan": fake_run(0.9, 100, 0.3, 2.0)}}
    res = {**aggregate(per_seed), "config": {"seeds": [0, 1], "quick": False}, "versions": {}, "wall_time_s": 1.0}
    md = tables_markdown(res)
    assert "70.0 ± 20.0 (50.0)" in md and "50.0 / 90.0" in md and "probe" in md
    assert all(f"| {row} |" in md for row in ROWS)


def test_cli_seed_lists():
    assert cli.types.seed_list("0,1,2") == (0, 1, 2)
    for bad in ("", "1,1", "-1", "a"):
        with pytest.raises(argparse.ArgumentTypeError):
            cli.types.seed_list(bad)


def test_knob_data_collects_the_size_asked_for_fresh_per_seed():
    from haptic_click.reproduce.pipeline import knob_data

    cfg = dataclasses.replace(ReproduceConfig.preset(quick=True), data_episodes=5, val_fraction=0.2)
    train, val = knob_data("stirrer", cfg, 0)
    assert len(train) + len(val) == 10 and len(val) == 2
    assert int(train.success.sum() + val.success.sum()) == 5
    again, _ = knob_data("stirrer", cfg, 0)
    np.testing.assert_array_equal(again.obs, train.obs)
    other, _ = knob_data("stirrer", cfg, 1)
    assert not np.array_equal(other.obs[:, :5], train.obs[:, :5])


def test_presets():
    assert ReproduceConfig.preset(quick=True).seeds == (0,)
    assert ReproduceConfig.preset(quick=False).seeds == (0, 1, 2)
    assert ReproduceConfig.preset(quick=True, seeds=(4, 5)).seeds == (4, 5)


# -- the task graph ------------------------------------------------------------------------------
def tiny_config(**kw) -> ReproduceConfig:
    """The quick preset on the stirrer cut to seconds: 5 evaluation episodes, 1 epoch, 2 Q iterations."""
    cfg = ReproduceConfig.preset(quick=True, knobs=("stirrer",), data_episodes=6, episodes=5, **kw)
    return dataclasses.replace(
        cfg,
        ours_epochs=1,
        elbo=dataclasses.replace(cfg.elbo, epochs=1),
        q=dataclasses.replace(cfg.q, iterations=2),
        q_paper=dataclasses.replace(cfg.q_paper, iterations=2),
    )


def test_the_task_graph_gives_run_knobs_result_and_files(tmp_path):
    """One (knob, seed) as tasks, in one process, equals `run_knob` (the steps in sequence), files included."""
    import json

    from haptic_click.reproduce import run_knob
    from haptic_click.reproduce.jobs import knob_result, knob_tasks, run_task
    from haptic_click.reproduce.workers import run_graph

    cfg = tiny_config()
    want = run_knob("stirrer", cfg, tmp_path / "seq", seed=1, progress=False)
    tasks, cpu = knob_tasks("stirrer", 1, cfg, tmp_path / "graph"), {}
    done = run_graph(run_task, tasks, workers=1, cpu=cpu)
    assert set(cpu) == set(tasks) and all(v >= 0 for v in cpu.values())
    got = knob_result("stirrer", 1, done, tmp_path / "graph")
    assert json.dumps(got, default=float) == json.dumps(want, default=float)  # the values and their order
    seq = json.loads((tmp_path / "seq" / "stirrer" / "policies.json").read_text())
    graph = json.loads((tmp_path / "graph" / "policies.json").read_text())
    assert graph == seq and set(graph) == {"non_recurrent", "lstm", "ours_no_explore", "ours", "ours_paper"}
    from haptic_click.reproduce.pipeline import REPRESENTATIONS, build_models

    assert tuple(build_models(cfg, 44, 3, 0)) == REPRESENTATIONS  # the graph's training tasks, one per model


class _T:
    def __init__(self, deps, cost):
        self.deps, self.cost, self.args = tuple(deps), cost, None


def test_critical_paths_order_and_checks():
    from haptic_click.reproduce.workers import critical_paths

    tasks = {"a": _T([], 1.0), "b": _T(["a"], 5.0), "c": _T(["a"], 2.0), "d": _T(["c"], 10.0)}
    assert critical_paths(tasks) == {"a": 13.0, "b": 5.0, "c": 12.0, "d": 10.0}
    with pytest.raises(ValueError, match="not a task"):
        critical_paths({"a": _T(["z"], 1.0)})
    with pytest.raises(ValueError, match="cycle"):
        critical_paths({"a": _T(["b"], 1.0), "b": _T(["a"], 1.0)})


def _sum_inputs(args, inputs):
    """A task for `run_graph` in spawned workers: its own number plus its inputs' results."""
    if args == "boom":
        raise ZeroDivisionError("task failed")
    return args + sum(inputs.values())


def test_run_graph_in_workers_matches_one_process_and_raises_a_tasks_error():
    from haptic_click.reproduce.jobs import Task
    from haptic_click.reproduce.workers import run_graph

    tasks = {i: Task(i, tuple(range(max(0, i - 2), i)), float(i % 3)) for i in range(8)}
    serial = run_graph(_sum_inputs, tasks, workers=1)
    assert serial[0] == 0 and serial[2] == 2 + serial[0] + serial[1]
    cpu: dict = {}
    assert run_graph(_sum_inputs, tasks, workers=2, cpu=cpu) == serial
    assert set(cpu) == set(tasks) and all(v >= 0 for v in cpu.values())  # each task's time, from its worker
    with pytest.raises(ZeroDivisionError, match="task failed"):
        run_graph(_sum_inputs, {**tasks, 8: Task("boom", (7,), 1.0)}, workers=2)
