"""`ReproduceConfig`: the budgets and the model choices of `reproduce`, with its full and quick presets."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from ..data.standard import DEFAULT, STANDARD
from ..learn.qlearn import QConfig
from ..learn.train import ELBOConfig
from ..models import HapticPOMDP
from ..sim.fingertip import MIRROR_Z
from ..sim.knobs import get_knob
from .tables import KNOBS


PRESET_DATA_EPISODES = 800
"""Successes and failures (each) the presets collect per knob and seed (`ReproduceConfig.data_episodes`)."""

PRESET_OURS_BATCH = 16
"""Ours' training batch in the presets (`ReproduceConfig.ours_batch_size`)."""

PRESET_OURS_EPOCHS = 16
"""Ours' epochs in the full preset, counted over 200 + 200 (`steps_of`): 4 over its 800 + 800."""

QUICK_EPOCHS, QUICK_OURS_EPOCHS, QUICK_Q_ITERATIONS = 20, 8, 50
"""The quick preset's budgets: half the full run's gradient steps for every representation (20 and,
ours, 8 epochs over 200 + 200: 5 and 2 over its 800 + 800) and 50 Algorithm 1 iterations (full:
150), so that it takes about 3 minutes on 2 cores. On the "tune" stream (seeds 0-2, 1000 episodes)
ours' stop policies went from 99.3 / 96.2 / 99.9 % (the full run's steps) to 98.9 / 94.0 / 99.7 %
(`bench/results/ablation_quick_budget.json`)."""

STANDARD_EPISODES = STANDARD[DEFAULT]["n_success"]
"""Successes (and as many failures) of the standard dataset's recipe, the unit of the presets' epochs (`steps_of`)."""


def steps_of(epochs: int, data_episodes: int | None) -> int:
    """Epochs over `data_episodes` successes and failures (each; None = the standard 200) that take as
    many gradient steps as `epochs` over the standard dataset's 200 + 200 (at least 1)."""
    n = STANDARD_EPISODES if data_episodes is None else data_episodes
    return max(1, round(epochs * STANDARD_EPISODES / n))


@dataclass
class ReproduceConfig:
    """Settings of `reproduce`."""

    seeds: tuple[int, ...] = (0, 1, 2)
    """One run per seed: new data (`data_episodes`: collected with that seed; the standard knobs-v2
    for seed 0 when None), splits, models and evaluation episodes. Tables report the mean, std and
    minimum across seeds."""
    quick: bool = False
    """Small budgets (`QUICK_EPOCHS`, `QUICK_OURS_EPOCHS`, `QUICK_Q_ITERATIONS`: about 5 min of CPU,
    3 min on 2 idle cores), still 500 evaluation episodes per cell."""
    knobs: tuple[str, ...] = KNOBS
    """Knobs to run."""
    episodes: int = 1000
    """Closed-loop evaluation episodes per cell and seed (500 in the quick preset). An episode costs
    about a millisecond of CPU, and at a success rate near 90 % a seed's rate moves by about ±2
    points with 1000 episodes, ±4 with 200, ±6 with 100 (95 % intervals)."""
    elbo: ELBOConfig = field(
        default_factory=lambda: ELBOConfig(epochs=40, patience=None, lr=3e-3, lr_schedule="cosine")
    )
    """Training of the representations (ours adds the `ours_*` helpers; `ours_paper` uses it as is):
    40 epochs (the presets: as many steps over their larger data, 10 over 800 + 800) from Adam's
    3e-3 falling to 0 along a cosine (every representation: the LSTM then
    predicts better at 10 steps, 0.63 against 0.73 on the stirrer, seed 0). 40 epochs at 1e-3 stop far
    from convergence (ours' "clicked yet" probe 0.91 on the speaker); 100 at 1e-3 with early
    stopping cost 2.2x the CPU and gave worse speaker policies on the tune stream (79-81 % against
    88 %, `bench/ablation_quick.py`)."""
    ours_free_nats: float = 3.0
    """Free nats of ours' KL terms (a later-work helper, chosen by the ablation; 0 = the paper's ELBO)."""
    ours_identity_init: bool = True
    """Identity-initialised (residual) transition of ours (a later-work helper, chosen by the ablation)."""
    ours_reward_weight: float = 50.0
    """Weight of ours' reward log-likelihood (1 = the ELBO): the labels are the only signal of
    whether the click has happened, and 44 observation terms outweigh one reward term."""
    ours_observation_mode: str = "delta"
    """Ours' decoder: "delta" explains the change of the frame (persistence is its zero), "absolute"
    the frame itself (the paper)."""
    ours_recognition_change: bool = True
    """Ours' recognition LSTM also reads the change of the frame o_t - o_{t-1} (the paper: o_t only)."""
    ours_memory: int | None = None
    """Width of a deterministic memory in ours' prior (`HapticPOMDP`'s ``memory_dim``: ``h_t =
    GRU(h_{t-1}, [s_{t-1}, a_t])`` read by the transition, as in PlaNet's RSSM; ours' state is then
    ``[s_t, h_t]``: give `q` ``reads="latent"`` so that its Q-network reads ``s_t`` alone); None =
    the paper's prior. 64 takes 3 % off the stirrer's 10-step error and 9 % off the fan's (past the
    LSTM's), under 1 % off the speaker's, with the full run's policies (`bench/results/ablation_memory.json`);
    off because at the quick run's budget the speaker's policy loses 2-5 points (90.6 / 89.6 / 92.0 %
    on seeds 0 / 1 / 2 against 92.6 / 94.8 / 94.6 %), below the quick run's 90 %."""
    ours_recognition_actions: bool = False
    """Ours' recognition: the observation LSTM also reads the actions (`HapticPOMDP`'s
    ``recognition_reads_actions``); False = the paper's two separate LSTMs."""
    ours_decoder_reads_frame: bool = True
    """Ours' decoder also reads the previous frame, p(o_t | s_t, o_{t-1}) (`HapticPOMDP`'s
    ``decoder_reads_frame``; rollouts feed it their own predictions). With `ours_persistence_init`
    and ours' 10-step frame loss (`ours_overshooting`), what makes ours a better predictor than
    persistence (`docs/concepts/elbo.md`); False and those off = ours before: worse than
    persistence at 5 and 10 steps, its speaker policy half a point better on 1000 "tune" episodes
    of each of seeds 0-4 (91.6 against 91.1 %, `bench/results/ablation_prediction_default.json`)."""
    ours_persistence_init: bool = True
    """Ours' delta decoder starts at "no change" (`HapticPOMDP`'s ``persistence_init``)."""
    ours_swap_halves: bool = False
    """Ours' ELBO trains also on every sequence with the two fingertips' cells exchanged
    (`ELBOConfig.swap_halves`; Q-learning and the probes use the recorded sequences only). On in
    the knobs' presets (`preset`, what `reproduce` runs), off here: the halves of your own
    recordings need not be two arrays. With `ours_epochs` 20 it costs what 40 epochs of the
    recorded sequences cost, and on the "tune" stream (quick preset, 300 episodes) it lifted the
    speaker from 89.7 / 88.7 / 86.3 % to 94.3 / 92.0 / 91.0 % (seeds 0-2), the fan (seed 0) from
    96.0 to 99.7 %, the stirrer from 94.0 to 95.0 %; with 40 epochs (twice the time) 95.0 / 90.3 /
    90.0, 95.7 and 96.0 % (`bench/results/ablation_swap.json`)."""
    ours_mirror: bool = False
    """On the knobs that turn both ways (`KnobSpec.turns_both_ways`: the stirrer and the speaker),
    ours' ELBO trains also on every sequence (and, with `ours_swap_halves`, every swapped copy)
    mirrored across the pads' midline (`ELBOConfig.channel_mirror` = `sim.fingertip.MIRROR_Z`): the
    mirror-image grasp turning the other way, as likely an episode there as the grasp itself. The
    fan always turns one way, so its mirror images are episodes that never happen: with them its
    policy fell from 99.8 to 62.4 % on the "tune" stream (seeds 0-2, quick preset,
    `bench/results/ablation_mirror.json`). Off here (your own recordings), on in the presets, with
    `ours_epochs` 12: on the "tune" stream the stirrer went from 96.3 to 97.8 %, the speaker from
    92.4 to 93.4 % (seeds 0-2), the fan (12 epochs, no mirror) stayed at 99.6 against 99.8 %, and
    the three knobs' ELBO together cost what they cost before (1.2x on each switch, 0.6x on the
    fan). With 20 epochs (twice the CPU on the switches) 97.2 and 94.0 %."""
    ours_epochs: int | None = None
    """Ours' training epochs (None = those of `elbo`; in the presets `PRESET_OURS_EPOCHS` over
    200 + 200, that is 4 over their 800 + 800, `steps_of`). Counted over 200 + 200 at a batch of
    32: 20 passes over the doubled sequences of `ours_swap_halves` would be as many steps as
    `elbo`'s 40 over the recorded ones; 12 over the four copies of `ours_mirror` are 1.2x that,
    12 over the fan's two 0.6x."""
    ours_batch_size: int | None = None
    """Ours' training batch (None = that of `elbo`, 32; the presets `PRESET_OURS_BATCH`, 16). A
    step's CPU is about 33 ms plus 1.7 ms per sequence (ours, quick preset), so halving the batch
    doubles the steps at about 1.2x the CPU. On the "tune" stream (1000 episodes of each of seeds
    0-2, 800 + 800 sequences) the speaker's policy went from 93.8 % (3 epochs at 32) to 94.7 % (3 at
    16), 96.2 % (92.6-94.7 -> 96.0-96.4) with 4 epochs at 16, at 1.55x the ELBO's CPU; 6 epochs at
    32 (2x the CPU) gave 95.6 %, 3 at 8 93.6 %, a learning rate of 6e-3 or 1e-2 at 32 92.8 / 93.0 %
    (`bench/results/ablation_ours_batch.json`)."""
    ours_overshooting: int = 10
    """Horizon K of ours' multi-step loss (`ELBOConfig.overshooting`; 0 = that of `elbo`, off)."""
    ours_overshooting_target: str = "frame"
    """What ours' multi-step loss scores when `ours_overshooting` > 0 (`ELBOConfig.overshooting_target`):
    "frame" = the predicted frames o_t + decoded changes, what Table I measures; "step" the decoded
    change of each step."""
    ours_overshooting_loss: str = "l2"
    """How ours' multi-step loss scores a predicted frame (`ELBOConfig.overshooting_loss`): "l2" its
    L2 error in units of its predicted std (what Table I measures), "gaussian" its log-density."""
    ours_overshooting_starts: int | None = 8
    """Random start times per sequence of ours' multi-step loss (`ELBOConfig.overshooting_starts`;
    None = every start: 2-4x the training time of 8, and no better on the seed-0 ablation)."""
    q: QConfig = field(
        default_factory=lambda: QConfig(
            gamma=0.98,
            ensemble=5,
            ensemble_training="joint",
            deviation_done=True,
            explore_from="success+failed_stops",
            explore_margin=2,
        )
    )
    """Q-learning of ours and of the learned baselines (`ours_no_explore`: the same, without
    exploration): Algorithm 1 with gamma 0.98 (chosen by `bench/ablation_control.py`: 0.9 makes
    "stop now" and "stop one step later" nearly equal in value), an imagined deviation that ends
    there (`QConfig.deviation_done`: bootstrapping it from Q at the imagined state made stopping
    before the click look good; `bench/ablation_quick.py`: fan seed 1 44.5 -> 100 %), five
    Q-networks averaged (one network's success swings by tens of points with its seed: 46.5-99.5 %
    on one fan run), trained jointly (`QConfig.ensemble_training`: about half the time of five
    separate runs, and as good on the fan model measured; `bench/ablation_q_seeds.py`), exploring
    from the successful sequences but their last 2 steps before the stop (`QConfig.explore_margin`:
    the paper marks those earlier stops -1 though they may have succeeded, which made the policy
    stop late) and from the turning steps before every stop that the rewards show failed
    (`explore_from="success+failed_stops"`: every earlier stop of such a sequence would have failed
    too); on the "tune" stream the stops came 0.02 s earlier on the stirrer, 0.01 on the speaker
    and 0.02 on the fan at the same or better success (`bench/results/ablation_explore_margin.json`)."""
    q_paper: QConfig = field(default_factory=QConfig)
    """Q-learning of `ours_paper`: the paper's Algorithm 1 as written."""
    fixed_hold: bool = True
    """Learned policies (not `ours_paper`) hold for the recorded plans' median hold, then Q
    decides only when to stop (the decision the paper learns); False lets Q pick every phase."""
    latent_dim: int = 16
    """State size of ours and of the non-recurrent encoder."""
    hidden_dim: int = 128
    """Hidden width of the networks (LSTMs included)."""
    data_episodes: int | None = None
    """Successes and failures (each) collected per knob and seed; None = the standard dataset's
    200 + 200 (knobs-v2 itself for seed 0). The presets collect 800 + 800 (`PRESET_DATA_EPISODES`)
    and train every representation for as many gradient steps as their epochs over 200 + 200 would
    take (`steps_of`): at the same training cost, ours' speaker policy went from 91.8 to 93.8 % on
    the "tune" stream (1000 episodes of each of seeds 0-2, quick preset); with the epochs as well
    (4x the training time) 97.7 % (`bench/ablation_quick.py`, `docs/concepts/qlearning.md`).
    Collecting is cheap (about a second of CPU per 1000 episodes); training is not."""
    val_fraction: float = 0.2
    """Held-out share of the sequences (prediction error, early stopping, the probe)."""
    workers: int = 3
    """Worker processes for `reproduce`'s tasks (one torch thread each; `reproduce.jobs`); 1 runs them
    in this process. The results do not depend on it. Three on two cores kept both busy (98 % of the
    full run's wall time)."""

    def ours_model(self, obs_dim: int, n_actions: int, seed: int, continuous_actions: bool = False) -> HapticPOMDP:
        """The `ours` representation of these settings, untrained (phases, or continuous actions of width A)."""
        return HapticPOMDP(
            obs_dim,
            n_actions,
            latent_dim=self.latent_dim,
            hidden_dim=self.hidden_dim,
            identity_init_transition=self.ours_identity_init,
            observation_mode=self.ours_observation_mode,
            recognition_change=self.ours_recognition_change,
            recognition_reads_actions=self.ours_recognition_actions,
            memory_dim=self.ours_memory or 0,
            seed=seed,
            continuous_actions=continuous_actions,
            decoder_reads_frame=self.ours_decoder_reads_frame,
            persistence_init=self.ours_persistence_init,
        )

    def ours_elbo(self, seed: int, knob: str | None = None) -> ELBOConfig:
        """The ELBO training of `ours`: `elbo` with ours' epochs, free nats, reward weight and helpers
        (`ours_mirror` only for a `knob` that turns both ways; None = data not of a knob)."""
        extra = {"swap_halves": True} if self.ours_swap_halves else {}
        if self.ours_mirror and knob is not None and get_knob(knob).turns_both_ways:
            extra["channel_mirror"] = tuple(int(i) for i in MIRROR_Z)
        if self.ours_epochs is not None:
            extra["epochs"] = self.ours_epochs
        if self.ours_batch_size is not None:
            extra["batch_size"] = self.ours_batch_size
        if self.ours_overshooting:  # 0: whatever `elbo` says (off by default)
            extra |= {
                "overshooting": self.ours_overshooting,
                "overshooting_target": self.ours_overshooting_target,
                "overshooting_loss": self.ours_overshooting_loss,
                "overshooting_starts": self.ours_overshooting_starts,
            }
        return dataclasses.replace(
            self.elbo, seed=seed, free_nats=self.ours_free_nats, reward_weight=self.ours_reward_weight, **extra
        )

    @classmethod
    def preset(cls, quick: bool, seeds: tuple[int, ...] | None = None, **overrides) -> "ReproduceConfig":
        """The full (3 seeds) or the `--quick` (seed 0) budget, ours with the knobs' `ours_swap_halves`
        and `ours_mirror`, on `PRESET_DATA_EPISODES` successes and failures (or the ``data_episodes``
        override; None = the standard dataset) with the gradient steps of 40 epochs over 200 + 200
        (`steps_of`; ours `PRESET_OURS_EPOCHS` at a batch of `PRESET_OURS_BATCH`; the quick preset
        half of them, `QUICK_EPOCHS` and `QUICK_OURS_EPOCHS`). Other overrides replace fields as
        given (``elbo``, ``ours_epochs`` included)."""
        n = overrides.pop("data_episodes", PRESET_DATA_EPISODES)
        elbo = cls().elbo
        epochs, ours_epochs = (QUICK_EPOCHS, QUICK_OURS_EPOCHS) if quick else (elbo.epochs, PRESET_OURS_EPOCHS)
        knobs = {
            "ours_swap_halves": True,
            "ours_mirror": True,
            "data_episodes": n,
            "ours_epochs": steps_of(ours_epochs, n),
            "ours_batch_size": PRESET_OURS_BATCH,
            "elbo": dataclasses.replace(elbo, epochs=steps_of(epochs, n)),
        }
        if quick:
            base = cls(
                seeds=(0,),
                quick=True,
                episodes=500,
                q=dataclasses.replace(cls().q, iterations=QUICK_Q_ITERATIONS),  # the full run's Q-learning
                q_paper=QConfig(iterations=QUICK_Q_ITERATIONS),
                **knobs,
            )
        else:
            base = cls(**knobs)
        if seeds is not None:
            base = dataclasses.replace(base, seeds=tuple(seeds))
        return dataclasses.replace(base, **overrides)
