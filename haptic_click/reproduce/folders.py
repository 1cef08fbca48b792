"""The layout of a `reproduce` folder: ``seed_<s>/<knob>/`` checkpoints, ``policies.json``, `load_policy`."""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..control.policy import LatentQPolicy
from ..store.checkpoint import load_checkpoint, load_q
from ..store.fileio import sha256_file
from ..store.runs import RunError

POLICIES = "policies.json"
"""Per knob and seed: the learned rows' files with their digests (written last)."""


def checkpoint_dir(run: str | os.PathLike, knob: str, seed: int | None = None) -> Path:
    """Folder of one knob's checkpoints in a `reproduce` output (`ours.pt`, `q_ours.pt`, ...).

    Args:
        run: the `reproduce` output folder.
        knob: knob name.
        seed: which seed's models; None = the first seed of the run's `results.json`
            (or the only `seed_*` folder).

    Raises:
        FileNotFoundError: the folder is not there.
    """
    run = Path(run)
    if seed is None:
        res = run / "results.json"
        if res.exists():
            seed = int(json.loads(res.read_text())["config"]["seeds"][0])
        else:
            found = sorted(run.glob("seed_*"))
            if len(found) != 1:
                raise FileNotFoundError(f"{run}: no results.json and {len(found)} seed_* folders; give the seed")
            seed = int(found[0].name.split("_", 1)[1])
    folder = run / f"seed_{seed}" / knob
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no checkpoints of {knob} for seed {seed} in this run")
    return folder


def load_policy(run: str | os.PathLike, knob: str, row: str = "ours", seed: int | None = None) -> LatentQPolicy:
    """A learned closed-loop policy of a `reproduce` output, as it was evaluated.

    Args:
        run: the `reproduce` output folder.
        knob: knob name.
        row: a learned row (`ours`, `ours_paper`, `ours_no_explore`, `lstm`, `non_recurrent`).
        seed: which seed's models (None: the run's first seed).
    """
    folder = checkpoint_dir(run, knob, seed)
    path = folder / POLICIES
    try:
        spec = json.loads(path.read_text())
        entry = spec[row] if isinstance(spec, dict) else None
    except FileNotFoundError:
        raise RunError(f"{path} is missing: an incomplete run (interrupted?); run reproduce again") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RunError(f"{path}: not valid JSON ({err})") from None
    except KeyError:
        raise RunError(f"{path}: no learned row {row!r}; rows: {sorted(spec)}") from None
    if not isinstance(entry, dict) or not {"model", "q", "hold_steps"} <= set(entry):
        raise RunError(f"{path}: damaged entry for {row!r}")
    for name, digest in entry.get("sha256", {}).items():
        if not (folder / name).is_file() or sha256_file(folder / name) != digest:
            raise RunError(f"{folder / name} is missing or does not match {path} (changed after the run)")
    return LatentQPolicy(
        load_checkpoint(folder / entry["model"]), load_q(folder / entry["q"]), name=row, hold_steps=entry["hold_steps"]
    )
