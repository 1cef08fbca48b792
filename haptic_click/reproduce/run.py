"""`reproduce`: every row of the paper's Tables I and II, over knobs and seeds, into one folder.

The (knob, seed) pairs run as a graph of small tasks (`jobs.knob_tasks`) in `cfg.workers`
processes; each pair's result is what `pipeline.run_knob` returns for it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from pathlib import Path
from typing import Any

from ..store.fileio import atomic_write_text, output_folder
from ..store.runs import versions
from .config import ReproduceConfig
from .folders import POLICIES
from .jobs import knob_result, knob_tasks, run_task
from .tables import aggregate, tables_markdown
from .workers import run_graph


def reproduce(
    cfg: ReproduceConfig, out: str | os.PathLike, force: bool = False, progress: bool = True
) -> dict[str, Any]:
    """Run everything and write `results.json` and `tables.md` into `out`.

    Seed `s` writes its checkpoints under `out/seed_<s>/<knob>/`.

    Raises:
        FileExistsError: `out/results.json` exists and `force` is False.
    """
    out = Path(out)
    if (out / "results.json").exists() and not force:
        raise FileExistsError(f"{out / 'results.json'} exists; pass --force to overwrite")
    if not cfg.seeds:
        raise ValueError("ReproduceConfig.seeds is empty")
    with output_folder(out):
        return _reproduce(cfg, out, progress)


def _reproduce(cfg: ReproduceConfig, out: Path, progress: bool) -> dict[str, Any]:
    for name in ("results.json", "tables.md"):  # the old results go first: never beside new checkpoints
        (out / name).unlink(missing_ok=True)
    for s in cfg.seeds:
        for k in cfg.knobs:
            (out / f"seed_{s}" / k / POLICIES).unlink(missing_ok=True)
    t0 = time.time()
    parallel = cfg.workers > 1
    tasks: dict = {}
    for s in cfg.seeds:
        for k in cfg.knobs:
            tasks.update(knob_tasks(k, s, cfg, out / f"seed_{s}" / k, progress=progress and not parallel))
    cpu: dict = {}
    done = run_graph(run_task, tasks, cfg.workers, cpu)
    per_seed: dict[int, dict[str, Any]] = {
        s: {k: knob_result(k, s, done, out / f"seed_{s}" / k) for k in cfg.knobs} for s in cfg.seeds
    }
    results: dict[str, Any] = aggregate(per_seed)
    results["seeds"] = {
        str(s): {knob: {k: v for k, v in r.items() if k != "history"} for knob, r in runs.items()}
        for s, runs in per_seed.items()
    }
    results["histories"] = {str(s): {knob: r["history"] for knob, r in runs.items()} for s, runs in per_seed.items()}
    results["config"] = dataclasses.asdict(cfg)
    results["versions"] = versions()
    results["wall_time_s"] = time.time() - t0
    results["task_cpu_s"] = {"/".join(str(p) for p in k if p is not None): round(v, 2) for k, v in cpu.items()}
    atomic_write_text(out / "results.json", json.dumps(results, indent=1, default=float))
    atomic_write_text(out / "tables.md", tables_markdown(results))
    return results
