"""Record closed-loop episodes of the learned policy as `.viser` replays for the docs.

Usage::

    python docs/make_replays.py --run runs/reproduce [--out docs/replays] [--force]
        [--knobs stirrer fan] [--episodes 50] [--seed S] [--fps 20]

For every knob of a `haptic-click reproduce` output folder (the first seed's ``ours``
policy, ``haptic_click.reproduce.load_policy``), run ``--episodes`` fresh episodes of the evaluation
seed stream (the same episodes as the closed-loop table for that seed) under
that policy, with its Q-values of every step; pick
one success and one failure, and write them with
``haptic_click.widgets.viewer.record`` as

* ``ours_<knob>_success.viser``: the first successful episode;
* ``ours_<knob>_failure.viser``: the first episode of the policy's most common
  failure reason;
* ``ours_<knob>_no_success_best.viser`` instead of the success, when the policy
  succeeded in none of the episodes: the failure closest to a success (clicked and
  stopped, nearest the click; then clicked; then stopped; then the rest);

plus ``index.json`` listing them (knob, outcome, file, episode, failure reason,
the policy's success rate over the episodes run). The docs' replays page lists
every ``.viser`` in ``docs/replays/``.

Every file is written atomically; nothing is overwritten without ``--force``
(checked for all outputs before any work). With ``--force``, recordings listed
by a previous ``index.json`` and not written again are removed, so the folder
never shows stale replays.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from haptic_click.sim import KNOB_NAMES

KNOBS = tuple(KNOB_NAMES)  # the one source: the simulator's knobs
INDEX = "index.json"


def run_knobs(run: Path, requested: list[str] | None) -> list[str]:
    """The knobs to record: requested, else those of ``results.json``, else the folders found."""
    if requested:
        knobs = list(requested)
    elif (run / "results.json").exists():
        knobs = list(json.loads((run / "results.json").read_text())["config"]["knobs"])
    else:
        knobs = [k for k in KNOBS if any(run.glob(f"seed_*/{k}"))]
    if not knobs:
        raise SystemExit(f"error: {run}: no knob folders (expected {run}/seed_<s>/<knob>/policies.json)")
    from haptic_click.reproduce import checkpoint_dir

    for k in knobs:
        try:
            folder = checkpoint_dir(run, k)
        except FileNotFoundError as e:
            raise SystemExit(f"error: {e}") from None
        if not (folder / "policies.json").exists():
            raise SystemExit(f"error: {folder / 'policies.json'} not found (a `haptic-click reproduce` output folder?)")
    return knobs


def policy_episodes(run: Path, knob: str, n: int, seed: int) -> list[dict[str, Any]]:
    """``n`` closed-loop episodes of ``knob`` under the learned policy, as viewer episode dicts."""
    from haptic_click.control.closed_loop import closed_loop
    from haptic_click.cli.view import rollout_as_dataset
    from haptic_click.control.policy import QRecorder
    from haptic_click.reproduce import load_policy
    from haptic_click.widgets.viewer import episode_from_dataset

    policy = QRecorder(load_policy(run, knob))
    res = closed_loop(policy, knob, n, seed=seed, batch_size=n, keep_rollout=True)  # one batch: q rows align
    out = res["rollouts"][0]
    T = out["obs"].shape[1]
    q = np.full((n, T, 3), np.nan)
    q[:, : len(policy.q)] = np.stack(policy.q, axis=1)  # row t: Q(s_t, .), which chose a_{t+1}
    q[np.arange(n), out["lengths"] - 1] = np.nan  # the last row of an episode has no decision
    ds = rollout_as_dataset(out, knob)
    eps = []
    for b in range(n):
        ep = episode_from_dataset(ds, b, q_values=q[b], name=f"{knob} #{b} ours")
        ep.update(
            episode=b,
            click_step=int(out["click_step"][b]),
            stop_step=int(out["stop_step"][b]),
            failure=str(out["failure"][b]),
            rate=float(res["rate"]),
        )
        eps.append(ep)
    return eps


def closeness(ep: dict[str, Any]) -> tuple:
    """Sort key: the failure nearest a success first."""
    click, stop = ep["click_step"], ep["stop_step"]
    if click >= 0 and stop >= 0:
        return (0, abs(stop - click), ep["episode"])
    if click >= 0:
        return (1, 0, ep["episode"])
    if stop >= 0:
        return (2, 0, ep["episode"])
    return (3, 0, ep["episode"])


def pick(eps: list[dict[str, Any]]) -> list[tuple[str, dict[str, Any]]]:
    """[(file tag, episode)]: a success (or the best failure) and a typical failure."""
    wins = [e for e in eps if e["outcome"] == "success"]
    fails = [e for e in eps if e["outcome"] != "success"]
    chosen: list[tuple[str, dict[str, Any]]] = []
    if wins:
        chosen.append(("success", wins[0]))
    elif fails:
        chosen.append(("no_success_best", min(fails, key=closeness)))
    taken = {e["episode"] for _, e in chosen}
    rest = [e for e in fails if e["episode"] not in taken]
    if rest:
        reason = Counter(e["failure"] for e in fails).most_common(1)[0][0]
        chosen.append(("failure", next((e for e in rest if e["failure"] == reason), rest[0])))
    return chosen


def readable(path: Path) -> None:
    """Give a file the usual rw-r--r-- (temp files start as rw-------; a web server must read these)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


def write_json(path: Path, data: Any, overwrite: bool) -> None:
    """Atomic write (temp file + rename); refuses an existing file unless ``overwrite``."""
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass --force")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=1)
            f.write("\n")
        readable(Path(tmp))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", required=True, type=Path, help="a `haptic-click reproduce` output folder")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path(__file__).resolve().parent / "replays",
        help="output folder (default: docs/replays)",
    )
    parser.add_argument("--knobs", nargs="+", choices=KNOBS, help="default: the run's knobs")
    parser.add_argument("--episodes", type=int, default=50, help="closed-loop episodes to choose from, per knob")
    parser.add_argument("--seed", type=int, help="evaluation seed (default: the run's first seed, else 0)")
    parser.add_argument("--fps", type=float, default=20.0, help="frames per second of the recordings")
    parser.add_argument("--force", action="store_true", help="overwrite existing recordings and index.json")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    run = args.run
    if not run.is_dir():
        raise SystemExit(f"error: {run}: not a folder")
    knobs = run_knobs(run, args.knobs)
    seed = args.seed
    if seed is None:  # the run's own evaluation seed
        results = run / "results.json"
        seed = int(json.loads(results.read_text())["config"]["seeds"][0]) if results.exists() else 0
    out = args.out
    tags = ("success", "no_success_best", "failure")
    targets = [out / INDEX] + [out / f"ours_{k}_{t}.viser" for k in knobs for t in tags]
    existing = [p for p in targets if p.exists()]
    if existing and not args.force:
        raise SystemExit(
            f"error: {existing[0]} exists ({len(existing)} output file(s) would be overwritten); pass --force"
        )
    out.mkdir(parents=True, exist_ok=True)

    import torch

    from haptic_click.widgets.viewer import record

    torch.set_num_threads(1)
    start = time.perf_counter()
    entries = []
    for knob in knobs:
        eps = policy_episodes(run, knob, args.episodes, seed)
        chosen = pick(eps)
        rate = eps[0]["rate"]
        if not any(tag == "success" for tag, _ in chosen):
            print(
                f"{knob}: the policy succeeded in none of {len(eps)} episodes; recording the best failure",
                file=sys.stderr,
            )
        for tag, ep in chosen:
            path = record(ep, out / f"ours_{knob}_{tag}.viser", fps=args.fps, overwrite=args.force)
            readable(path)
            entries.append(
                {
                    "knob": knob,
                    "outcome": "success" if tag == "success" else ep["failure"],
                    "file": path.name,
                    "kind": tag,
                    "episode": ep["episode"],
                    "best_available": tag == "no_success_best",
                    "policy": "ours",
                    "success_rate": rate,
                    "episodes_run": len(eps),
                    "click_step": ep["click_step"],
                    "stop_step": ep["stop_step"],
                }
            )
            print(f"{knob:8s} {tag:16s} episode {ep['episode']:3d} ({entries[-1]['outcome']}) -> {path}")
    index = {
        "run": str(run),
        "policy": "ours of the run's first seed (reproduce.load_policy)",
        "seed": seed,
        "seed_stream": "evaluate",
        "recordings": entries,
    }
    previous = out / INDEX
    if previous.exists():  # with --force: drop recordings of the previous index that were not rewritten
        try:
            old = {r["file"] for r in json.loads(previous.read_text()).get("recordings", [])}
        except (ValueError, KeyError, TypeError):
            old = set()
        for name in old - {e["file"] for e in entries}:
            stale = out / Path(name).name
            if stale.suffix == ".viser" and stale.exists():
                stale.unlink()
    write_json(out / INDEX, index, overwrite=args.force)
    print(f"wrote {len(entries)} recordings and {out / INDEX} in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
