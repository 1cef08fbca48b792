"""`KnobVectorEnv`: N grasp-and-turn episodes as one Gymnasium vector environment.

Backed by one `BatchSim` of N episodes (the compiled kernel by default), with
Gymnasium 1.x's next-step autoreset: the step after an episode ends resets
that sub-environment (its action is ignored; reward 0, not terminated, not
truncated). Sub-environment i is exactly the `KnobEnv` seeded with `seed + i`
and reset without a seed after each of its episodes, as in
`gymnasium.vector.SyncVectorEnv`; the registered ids make it with
`gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from .batch import BatchSim
from .env import check_positive_int
from .fingertip import N_TAXELS
from .kernel import resolve_kernel
from .knobs import KnobSpec, get_knob


class KnobVectorEnv(gym.vector.VectorEnv):
    """N knob episodes stepped together, each as `KnobEnv` would step it.

    Observations [N, 44] float32, actions [N] ints in {0, 1, 2} (see
    `KnobEnv`), rewards [N] float (the expert labels). Infos: `success` [N]
    and `t` [N] with their `_success`, `_t` masks.

    Args:
        num_envs: number of sub-environments (int >= 1).
        knob: knob name or `KnobSpec`.
        max_steps: truncation horizon in control steps (int >= 1).
        kernel: "numba" or "numpy"; None reads `$HAPTIC_CLICK_KERNEL`.
        render_mode: unused.
        max_episode_steps: accepted from `make_vec`; truncation is `max_steps`.
    """

    metadata = {"render_modes": [], "render_fps": 20, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        knob: str | KnobSpec = "stirrer",
        max_steps: int = 160,
        kernel: str | None = None,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
    ):
        self.num_envs = check_positive_int("num_envs", num_envs)
        self.max_steps = check_positive_int("max_steps", max_steps)
        self.knob = get_knob(knob)
        self.kernel = resolve_kernel(kernel)
        self.render_mode = render_mode
        self.single_observation_space = spaces.Box(-1.0, 1.0, (N_TAXELS,), np.float32)
        self.single_action_space = spaces.Discrete(3)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self.sim: BatchSim | None = None
        self._ended = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Start an episode in every sub-environment.

        Args:
            seed: None (keep each sub-environment's generator, or seed it from
                the OS the first time), an int (sub-environment i gets seed + i)
                or a list of N seeds or Nones.
            options: unused.

        Returns:
            obs [N, 44] float32 and the infos.
        """
        seeds = self._seed_list(seed)
        if self.sim is not None:
            self.sim.sync_generators()  # the running episodes' generators, to just after their last read
        for i, s in enumerate(seeds):
            if s is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(s)
        self.sim = BatchSim(self.knob, list(self._rngs), max_steps=self.max_steps, kernel=self.kernel, draw_ahead=True)
        obs = self.sim.reset()
        self._ended[:] = False
        return obs, self._infos()

    def step(self, actions):
        """Step the running sub-environments; reset those whose episode ended at the last step.

        Args:
            actions: [N] ints in {0, 1, 2}.

        Returns:
            obs [N, 44] float32, rewards [N] float64, terminations [N] bool,
            truncations [N] bool, infos.
        """
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, term, trunc = self.sim.step(actions)
        reward = reward.astype(np.float64)
        rows = np.flatnonzero(self._ended)
        if len(rows):
            obs[rows] = self.sim.reset_rows(rows, [self._rngs[i] for i in rows])
            reward[rows], term[rows], trunc[rows] = 0.0, False, False
        self._ended = term | trunc
        return obs, reward, term, trunc, self._infos()

    def _seed_list(self, seed) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed must be None, an int or a list of {self.num_envs} seeds, got {len(seeds)}")
        return seeds

    def _infos(self) -> dict[str, Any]:
        s, every = self.sim, np.ones(self.num_envs, dtype=bool)
        return {"success": s.success.copy(), "_success": every, "t": s.ep_t.copy(), "_t": every}
