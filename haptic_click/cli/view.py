"""`haptic-click view`: the episodes it offers (data, or a reproduce run's policy) and the viewer serving them."""

from __future__ import annotations

import os
from types import SimpleNamespace
from typing import Any

import numpy as np

from .types import CLIError


def cmd_view(args) -> None:
    """Serve the 3D viewer of recorded (or closed-loop) episodes on 127.0.0.1."""
    try:
        from ..widgets.viewer import serve
    except ImportError as e:  # the interactive layer is an extra
        raise CLIError(f"the viewer needs the [notebooks] extra ({e})") from None
    episodes = episodes_for_cli(args.knob, run=args.run, episode=args.episode, seed=args.seed)
    serve(episodes, port=args.port, block=True)


def episodes_for_cli(
    knob: str, run: str | os.PathLike | None = None, episode: int = 0, seed: int = 0, n: int = 6
) -> list[dict[str, Any]]:
    """Episodes for ``haptic-click view``: ``n`` consecutive ones, episode ``episode`` first.

    Args:
        knob: "stirrer", "speaker" or "fan".
        run: a ``haptic-click reproduce`` folder: fresh closed-loop episodes (the "evaluate"
            seed stream, as ``closed_loop``) under its learned policy ``ours``
            (`haptic_click.reproduce.load_policy`: its first seed), with its Q-values. None:
            chance-controller data, the standard dataset knobs-v2 for seed 0, freshly collected otherwise.
        episode: index of the first episode (in the dataset, or in the evaluation stream).
        seed: dataset / evaluation seed.
        n: how many episodes to offer in the menu.
    """
    from ..widgets.episodes import episode_from_dataset

    if run is None:
        from ..data.collection import collect
        from ..data.standard import load_standard

        ds = (
            load_standard(knob=knob)
            if seed == 0
            else collect(knob, (episode + n + 1) // 2, (episode + n + 1) // 2, seed=seed, progress=False)
        )
        if not 0 <= episode < len(ds):
            raise ValueError(f"--episode {episode}: the {knob} data has {len(ds)} episodes")
        return [episode_from_dataset(ds, i, name=f"{knob} #{i}") for i in range(episode, min(episode + n, len(ds)))]
    from ..control.policy import QRecorder
    from ..reproduce.folders import load_policy
    from ..sim import BatchSim, episode_seeds, rollout

    policy = QRecorder(load_policy(run, knob))
    out = rollout(BatchSim(knob, episode_seeds(seed, "evaluate", episode, episode + n)), policy)
    q = np.stack(policy.q + policy.q[-1:], axis=1)  # Q(s_t, .) of row t; the last row repeats
    ds = rollout_as_dataset(out, knob)
    return [episode_from_dataset(ds, b, q_values=q[b], name=f"{knob} #{episode + b} ours") for b in range(n)]


def rollout_as_dataset(out: dict[str, Any], knob: str) -> SimpleNamespace:
    """A closed-loop rollout (`sim.rollout`'s arrays) with the fields of a dataset, for `episode_from_dataset`:
    its ground truth is the rollout itself (the viewer shows the knob's angle and the clicks)."""
    fields = ("obs", "actions", "rewards", "lengths", "success")
    return SimpleNamespace(**{k: out[k] for k in fields}, truth=out, meta={"knob": knob})
