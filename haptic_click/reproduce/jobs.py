"""`reproduce` as a graph of small tasks, so that parallel workers stay busy to the end.

One (knob, seed) is a data task, a training task per representation, a Q-learning task per
learned row (`LEARNED_ROWS`: Algorithm 1, then the row closed loop) and one task for the rows
that learn no representation (chance, timer, threshold, and the oracle beside them). A task
waits for the tasks it reads (`Task.deps`); `workers.run_graph` runs each as soon as they are
done, the longest remaining chain first. Every task draws only from its own seeded
generators, so the results do not depend on the order, on the workers, or on the tasks
running in one process or many.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

from .config import ReproduceConfig
from .pipeline import (
    LEARNED_ROWS,
    REPRESENTATIONS,
    blind_policies,
    build_models,
    evaluate_rows,
    fit_row,
    knob_data,
    train_models,
    write_policies,
)
from .tables import PROBED, ROWS

COST = {
    ("data", None): 0.1,
    ("train", "ours"): 45.0,
    ("train", "ours_paper"): 29.9,
    ("train", "lstm"): 15.9,
    ("train", "non_recurrent"): 21.3,
    ("train", "chance"): 0.1,
    ("train", "last_frame"): 0.1,
    ("q", "lstm"): 21.3,
    ("q", "non_recurrent"): 6.3,
    ("q", "ours"): 6.4,
    ("q", "ours_no_explore"): 5.3,
    ("q", "ours_paper"): 3.5,
    ("blind", None): 0.6,
}
"""Each task's CPU seconds in the quick run (``task_cpu_s`` of its ``results.json``: three workers on
two cores, the mean of the three knobs' seed 0), only to order them."""


class Task(NamedTuple):
    """One task of the graph: what `run_task` gets, the tasks it reads, its cost (for the order)."""

    args: tuple
    deps: tuple
    cost: float


def knob_tasks(knob: str, seed: int, cfg: ReproduceConfig, folder: Path, progress: bool = False) -> dict:
    """The tasks of one (knob, seed), by key ``(knob, seed, kind, name)``; checkpoints go to `folder`."""

    def key(kind, name=None):
        return (knob, seed, kind, name)

    def task(kind, name, deps):
        return Task((kind, knob, seed, name, cfg, folder, progress), tuple(deps), COST[kind, name])

    tasks = {key("data"): task("data", None, [])}
    for name in REPRESENTATIONS:
        tasks[key("train", name)] = task("train", name, [key("data")])
    for row, (name, _) in LEARNED_ROWS.items():
        tasks[key("q", row)] = task("q", row, [key("data"), key("train", name)])
    tasks[key("blind")] = task("blind", None, [key("data")])
    return tasks


def run_task(args: tuple, inputs: dict) -> Any:
    """Run one task (in a worker process, or in this one) on one torch and one BLAS thread; `inputs`: its deps' results.

    Returns:
        data: ``(train, val)``; train: ``(train_models result, the trained model)``; q and blind:
        the `evaluate_rows` result of their rows.
    """
    import torch
    from threadpoolctl import threadpool_limits

    kind, knob, seed, name, cfg, folder, progress = args
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small models; one process per core
    try:
        with threadpool_limits(1):  # numpy's and scikit-learn's BLAS too (the probes' solver)
            return _run(kind, knob, seed, name, cfg, folder, progress, inputs)
    finally:
        torch.set_num_threads(threads)


def _run(kind, knob, seed, name, cfg, folder, progress, inputs) -> Any:
    """`run_task`'s work, by task kind."""
    if kind == "data":
        return knob_data(knob, cfg, seed)
    train, val = inputs[knob, seed, "data", None]
    if kind == "train":
        model = build_models(cfg, train.obs_dim, train.n_actions, seed)[name]
        return train_models({name: model}, train, val, cfg, seed, folder, progress, knob), model
    if kind == "q":
        _, model = inputs[knob, seed, "train", LEARNED_ROWS[name][0]]
        policy = fit_row(name, model, train, cfg, seed, folder, progress)
        return {**evaluate_rows({name: policy}, knob, cfg, seed, oracle=False), "hold_steps": policy.hold_steps}
    if kind == "blind":
        return evaluate_rows(blind_policies(train, knob, seed), knob, cfg, seed)
    raise ValueError(f"unknown task kind {kind!r}")


def knob_result(knob: str, seed: int, done: dict, folder: Path | None) -> dict[str, Any]:
    """The result of one (knob, seed) from its finished tasks (`run_knob`'s layout), in the tables' orders;
    with a `folder`, writes its ``policies.json`` (after every Q-network it names)."""
    scores = [done[knob, seed, "train", n][0] for n in REPRESENTATIONS]
    rows = [done[knob, seed, "q", row] for row in LEARNED_ROWS]
    blind = done[knob, seed, "blind", None]
    if folder is not None:
        write_policies(folder, {row: r["hold_steps"] for row, r in zip(LEARNED_ROWS, rows)})
    return {
        "prediction": _merged(scores, "prediction", REPRESENTATIONS),
        "success": _merged(rows + [blind], "success", ROWS),
        "timing": _merged(rows + [blind], "timing", ROWS),
        "history": _merged(scores, "history", REPRESENTATIONS),
        "probe": _merged(scores, "probe", PROBED),
        "timer_plan": blind["timer_plan"],
    }


def _merged(parts: list[dict], field: str, order) -> dict:
    """The `field` dicts of `parts` merged, in `order` (names missing from every part left out)."""
    found = {}
    for part in parts:
        found.update(part[field])
    return {name: found[name] for name in order if name in found}
