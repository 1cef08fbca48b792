"""Training of any `Representation` on its loss (checkpoints: `haptic_click.store.checkpoint`).

For `HapticPOMDP` the loss is the negative ELBO
(paper §III-C); the baselines bring their own losses through the same
``model.loss(batch, generator, options)``. Training is deterministic on CPU
for a seed: the shuffling and every reparameterised sample come from
explicit generators; the model's initialisation comes from its own ``seed``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from ..store.checkpoint import (  # noqa: F401  (re-exported: the checkpoint API's former home)
    SCHEMA_VERSION,
    CheckpointError,
    load_checkpoint,
    read_checkpoint,
    save_checkpoint,
)
from ..data.batches import iterate_batches  # noqa: F401  (re-exported: its former home)
from ..data.dataset import HapticDataset
from ..data.normalise import ScaleWarning, check_scale
from ..models import Representation
from ..models.base import batch_mask
from ..models.elbo import OVERSHOOT_FROM, OVERSHOOT_LOSSES, OVERSHOOT_TARGETS, ELBOOptions

OPTIMIZERS = ("adam", "adadelta")
LR_SCHEDULES = ("constant", "cosine")
_DEFAULT_LR = {"adam": 1e-3, "adadelta": 1.0}


class TrainingError(RuntimeError):
    """Training cannot go on (a non-finite loss or gradient)."""


@dataclasses.dataclass
class ELBOConfig:
    """Settings of `train_elbo`. Every later-work helper is off by default.

    The helpers that shape the model itself live in the model's constructor,
    not here: ``HapticPOMDP(std_floor=..., identity_init_transition=...)``.
    """

    epochs: int = 200
    """Maximum number of passes over the training set (early stopping usually ends sooner)."""
    batch_size: int = 32
    """Sequences per minibatch."""
    length_groups: int = 1
    """Training batches: the shuffled sequences of every this many batches are sorted by length
    before they are cut, and the batches are then shuffled (`haptic_click.data.batches.length_grouped`).
    A batch is padded to its longest sequence: on the speaker's training copies 74 % of the padded
    steps are real with random batches, 92 % with 4 groups, 95 % with 8. 1 = off (every batch a
    random draw). The presets leave it off: on ours (quick preset, 8 groups, "tune" stream, the three
    knobs' seeds 0-2, 1000 episodes each) the mean success was 96.4 % either way and the CPU time
    within the machine's noise, as most of ours' step does not grow with the length (the 10-step
    frame loss from 8 starts); `bench/results/ablation_length_groups.json`. For recordings whose
    lengths differ more than the knobs' 26-86 steps it saves more."""
    optimizer: str = "adam"
    """``"adam"`` or ``"adadelta"`` (the paper's)."""
    lr: float | None = None
    """Learning rate; ``None`` = 1e-3 for Adam, 1.0 for AdaDelta."""
    lr_schedule: str = "constant"
    """``"constant"``, or ``"cosine"``: the step falls from `lr` to 0 over `epochs` along half a
    cosine (set at the start of each epoch), so that a large early step need not stay large at the end."""
    weight_decay: float = 0.0
    """L2 weight decay of the optimiser."""
    patience: int | None = 20
    """Stop after this many epochs without a better validation loss (``None`` = never)."""
    min_delta: float = 0.0
    """Smallest decrease of the validation loss that counts as better."""
    restore_best: bool = True
    """With validation data, end with the weights of the best validation epoch."""
    seed: int = 0
    """Seed of the shuffling and of the reparameterised samples."""
    kl_anneal_epochs: int = 0
    """Raise the KL weight linearly from 1/n to 1 over this many epochs (0 = off)."""
    free_nats: float = 0.0
    """Per-step KL below this many nats is not penalised (0 = off)."""
    overshooting: int = 0
    """Horizon K of an extra multi-step observation loss, k = 1..K (0 = off)."""
    overshooting_weight: float = 1.0
    """Weight of the multi-step loss."""
    overshooting_target: str = "step"
    """What overshooting scores (`HapticPOMDP`): ``"step"`` each step's own observation term
    (for the delta decoder, the change of that step), ``"frame"`` the frame the k-step rollout
    predicts (``o_t`` plus the decoded changes: what multi-step prediction is scored on)."""
    overshooting_loss: str = "gaussian"
    """How the ``"frame"`` target is scored: ``"gaussian"`` (its log-density) or ``"l2"`` (the L2
    error of the predicted frame, in units of its predicted std: what Table I measures; its
    minimiser is a median, so rare changes are not smeared over every step), or ``"l2_flat"`` (the
    L2 error in one unit per batch: every start weighs the same, as in Table I's mean)."""
    overshooting_starts: int | None = None
    """Roll the ``"frame"`` multi-step loss out from this many random start times per sequence and
    batch (an unbiased estimate of the sum over every start, at ``n / T`` of its cost); ``None`` =
    every start."""
    overshooting_from: str = "sample"
    """Where the multi-step rollouts start: ``"sample"`` the posterior sample the one-step terms
    read (PlaNet's overshooting), ``"mean"`` the posterior mean, the state `predict` rolls out
    (a rollout trained from noisy samples learns forecasts shrunk towards the average change)."""
    kl_balance: float = 0.0
    """KL balancing ``alpha`` (later work, DreamerV2; 0 = off): ``alpha`` of the transition KL
    trains the prior towards the posterior and is never clamped by `free_nats`, ``1 - alpha``
    regularises the posterior. With free nats alone a step whose KL is below the threshold
    gives the transition no gradient at all."""
    grad_clip: float | None = None
    """Clip the global gradient norm to this value (``None`` = off)."""
    reward_weight: float = 1.0
    """Multiplier of the reward log-likelihood ``log p(r_t | s_t)`` (1 = the ELBO). The labels
    are the only signal that says whether the click has happened; the 44 observation terms
    outweigh one reward term, so a weight > 1 makes the state keep the click."""
    swap_halves: bool = False
    """Train also on a copy of every training sequence with the first and the second half of its
    channels exchanged (`with_swapped_halves`; the validation data stay as they are): for two
    fingertip arrays, each grasp as the other finger felt it. The knobs' two pads are drawn
    alike but not mirror-exactly (one offset moves both contact lines), so the copies are
    plausible grasps rather than exact ones. Twice the sequences per epoch, twice the time."""
    channel_mirror: tuple[int, ...] | None = None
    """A permutation of the observation channels, ``mirror[i]`` the channel that takes channel
    ``i``'s place, under which a sequence stays a plausible one with the same actions and
    rewards: training adds the permuted copy of every sequence (after `swap_halves`, of its
    copies too: four times the sequences with both). For the knobs' frames,
    `haptic_click.sim.fingertip.MIRROR_Z`: each fingertip mirrored across its pad's midline,
    the mirror-image grasp turning the other way. ``None`` = off; the validation data stay as
    they are."""
    augment_gain: float = 0.0
    """Each training batch's frames are multiplied, per sequence and channel, by a gain drawn anew
    every epoch uniformly from ``[1 - g, 1 + g]`` (`gain_jitter`; the validation data stay as they
    are; 0 = off). For frames normalised as the paper does (the reading at grasp subtracted, a
    fixed scale per cell), a cell's gain spread (the simulator's 0.85-1.15) multiplies the frame
    exactly so: each sequence is seen as a differently calibrated sensor would have read it, at no
    extra cost per epoch. Measured on ours' speaker (quick preset, "tune" stream, seeds 0-2): 0.15
    and 0.3 both gave 91.0 % against 92.4 % without (`bench/results/ablation_speaker_regularise.json`),
    so the presets leave it off."""

    def validate(self) -> None:
        """Raise ``ValueError`` on an impossible setting."""
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {OPTIMIZERS}, got {self.optimizer!r}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"lr_schedule must be one of {LR_SCHEDULES}, got {self.lr_schedule!r}")
        if self.epochs < 0 or self.batch_size < 1:
            raise ValueError("epochs must be >= 0 and batch_size >= 1")
        if self.length_groups < 1:
            raise ValueError(f"length_groups must be >= 1, got {self.length_groups}")
        if self.patience is not None and self.patience < 1:
            raise ValueError("patience must be >= 1 or None")
        if self.kl_anneal_epochs < 0 or self.free_nats < 0 or self.overshooting < 0:
            raise ValueError("kl_anneal_epochs, free_nats and overshooting must be >= 0")
        if self.overshooting_target not in OVERSHOOT_TARGETS:
            raise ValueError(
                f"overshooting_target must be one of {OVERSHOOT_TARGETS}, got {self.overshooting_target!r}"
            )
        if self.overshooting_loss not in OVERSHOOT_LOSSES:
            raise ValueError(f"overshooting_loss must be one of {OVERSHOOT_LOSSES}, got {self.overshooting_loss!r}")
        if self.overshooting_from not in OVERSHOOT_FROM:
            raise ValueError(f"overshooting_from must be one of {OVERSHOOT_FROM}, got {self.overshooting_from!r}")
        if self.overshooting_starts is not None and self.overshooting_starts < 1:
            raise ValueError(f"overshooting_starts must be >= 1 or None, got {self.overshooting_starts}")
        if self.overshooting_starts is not None and self.overshooting_target != "frame":
            raise ValueError(
                'overshooting_starts applies to overshooting_target="frame" only (the "step" loss uses every start)'
            )
        if not 0 <= self.kl_balance < 1:
            raise ValueError(f"kl_balance must be in [0, 1), got {self.kl_balance}")
        if self.channel_mirror is not None:
            perm = np.asarray(self.channel_mirror)
            if perm.ndim != 1 or not np.array_equal(np.sort(perm), np.arange(len(perm))):
                raise ValueError("channel_mirror must be a permutation of 0 .. obs_dim - 1")
        if not 0 <= self.augment_gain < 1:
            raise ValueError(f"augment_gain must be in [0, 1), got {self.augment_gain}")
        if not (self.reward_weight >= 0 and math.isfinite(self.reward_weight)):
            raise ValueError(f"reward_weight must be a finite number >= 0, got {self.reward_weight}")

    def epoch_lr(self, lr: float, epoch: int) -> float:
        """The optimiser's step in a 0-based epoch, from its initial step `lr` and `lr_schedule`."""
        if self.lr_schedule == "cosine":
            return 0.5 * lr * (1.0 + math.cos(math.pi * epoch / max(self.epochs, 1)))
        return lr

    def loss_options(self, epoch: int) -> ELBOOptions:
        """Loss switches for a 0-based epoch (KL weight after annealing)."""
        kl_weight = 1.0
        if self.kl_anneal_epochs > 0:
            kl_weight = min(1.0, (epoch + 1) / self.kl_anneal_epochs)
        return ELBOOptions(
            kl_weight,
            self.free_nats,
            self.overshooting,
            self.overshooting_weight,
            self.reward_weight,
            self.kl_balance,
            self.overshooting_target,
            self.overshooting_loss,
            self.overshooting_starts,
            self.overshooting_from,
        )


def _need_dataset(data: Any, option: str) -> None:
    """Raise ValueError unless `data` is a `HapticDataset` (what `option` copies channels of)."""
    if not isinstance(data, HapticDataset):
        raise ValueError(f"{option} needs a HapticDataset to train on, got {type(data).__name__}")


def with_swapped_halves(data: HapticDataset) -> HapticDataset:
    """`data` followed by a copy of each sequence whose first and second halves of channels are exchanged.

    For the knobs' frames (``D = 44``) the halves are the two fingertips' 22 cells
    (`ELBOConfig.swap_halves`); actions, rewards and the truth are the sequence's own.

    Raises:
        ValueError: not a `HapticDataset` (a batch dict), or an odd observation width.
    """
    _need_dataset(data, "swap_halves")
    if data.obs_dim % 2:
        raise ValueError(f"swap_halves needs an even observation width (two arrays), got {data.obs_dim}")
    return with_permuted_channels(data, np.roll(np.arange(data.obs_dim), data.obs_dim // 2), "swap_halves")


def with_permuted_channels(data: HapticDataset, perm: Any, option: str = "channel_mirror") -> HapticDataset:
    """`data` followed by a copy of each sequence whose channel ``i`` holds the original's channel ``perm[i]``.

    Actions, rewards and the truth are the sequence's own (`ELBOConfig.channel_mirror`).

    Raises:
        ValueError: not a `HapticDataset` (a batch dict), or `perm` not a permutation of its channels.
    """
    _need_dataset(data, option)
    perm = np.asarray(perm)
    if not np.array_equal(np.sort(perm), np.arange(data.obs_dim)):
        raise ValueError(f"{option}: {len(perm)} channels permuted, the data have {data.obs_dim}")
    copy_ = data.subset(np.arange(len(data)))
    copy_.obs = data.obs[..., perm]
    return HapticDataset.concat([data, copy_])


def _epoch_seed(seed: int, epoch: int) -> int:
    return int(np.random.SeedSequence([int(seed), int(epoch)]).generate_state(1)[0])


def gain_jitter(batch: dict[str, torch.Tensor], gain: float, generator: torch.Generator) -> dict[str, torch.Tensor]:
    """`batch` with its ``obs`` multiplied by gains uniform in ``[1 - gain, 1 + gain]``, one per sequence and channel.

    The other entries are the batch's own (not copied); ``obs`` is a new tensor.
    """
    obs = batch["obs"]
    g = torch.rand(obs.shape[0], 1, obs.shape[-1], generator=generator, dtype=obs.dtype)
    return {**batch, "obs": obs * (1.0 + gain * (2.0 * g - 1.0))}


def _run_epoch(model, data, cfg, options, generator, optimizer=None, epoch=0, on_fail=None):
    """One pass; trains when ``optimizer`` is given. Returns step-weighted mean terms."""
    sums: dict[str, float] = {}
    total = 0
    seed = _epoch_seed(cfg.seed, epoch) if optimizer is not None else None
    part = "training" if optimizer is not None else "validation"
    jitter = None
    if optimizer is not None and cfg.augment_gain > 0:  # its own stream: the other draws stay as they were
        jitter = torch.Generator().manual_seed(_epoch_seed(cfg.seed + 1, epoch))
    batches = iterate_batches(data, cfg.batch_size, optimizer is not None, seed, cfg.length_groups)
    for i, batch in enumerate(batches):
        if jitter is not None:
            batch = gain_jitter(batch, cfg.augment_gain, jitter)
        loss, terms = model.loss(batch, generator, options)
        terms = {"loss": float(loss.detach()), **terms}
        if not math.isfinite(terms["loss"]):
            on_fail(f"{part} loss is {terms['loss']} at epoch {epoch + 1}, batch {i}")
        if optimizer is not None:
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            params = [p for p in model.parameters() if p.requires_grad]
            max_norm = cfg.grad_clip if cfg.grad_clip is not None else math.inf
            norm = float(torch.nn.utils.clip_grad_norm_(params, max_norm))
            if not math.isfinite(norm):
                on_fail(f"gradient norm is {norm} at epoch {epoch + 1}, batch {i}")
            optimizer.step()
            terms["grad_norm"] = norm
        w = int(batch_mask(batch).sum())
        total += w
        for k, v in terms.items():
            sums[k] = sums.get(k, 0.0) + w * v
    return {k: v / max(total, 1) for k, v in sums.items()}


def train_elbo(
    model: Representation,
    train: Any,
    val: Any = None,
    config: ELBOConfig | None = None,
    progress: bool = True,
    checkpoint_dir: str | os.PathLike | None = None,
) -> dict[str, Any]:
    """Fit a representation by minimising ``model.loss`` (the negative ELBO for ours).

    Args:
        model: any `Representation`; one without trainable parameters
            (the chance predictor) is ``fit(train)`` instead.
        train: a ``HapticDataset`` or a batch dict (see `iterate_batches`).
        val: held-out data for early stopping (evaluated with the plain loss,
            no annealing or helpers, and the same noise every epoch).
        config: settings; ``None`` = ``ELBOConfig()``.
        progress: show a tqdm bar over epochs.
        checkpoint_dir: if given, ``last.pt`` is written after every good epoch
            and ``best.pt`` at every validation improvement.

    Returns:
        History: ``epoch`` (list), ``train`` and ``val`` (dicts of per-epoch
        lists of every term, ``loss`` included; ``val`` empty without data),
        ``kl_weight``, ``lr`` (the optimiser's step in each epoch), ``time_s``, ``best_epoch``,
        ``stopped_early``, ``config``.

    Raises:
        TrainingError: on a non-finite loss or gradient; the model is restored
            to the last good epoch and ``last.pt`` on disk is left as it was.
        ValueError: data the model cannot read (observation width, action kind or count),
            in one line naming the field.

    Warns:
        ScaleWarning: observations far outside the unit scale (raw sensor counts, say):
            normalise them first (`haptic_click.normalise`).
    """
    cfg = config or ELBOConfig()
    cfg.validate()
    for role, part in (("train", train), ("val", val)):
        if part is None or not hasattr(part, "obs_dim"):
            continue  # batch dicts are checked tensor by tensor inside the model
        model.check_data(part, role)
        problem = check_scale(part)
        if problem:
            warnings.warn(ScaleWarning(f"{role} data: {problem}"), stacklevel=2)
    if cfg.swap_halves:
        train = with_swapped_halves(train)
    if cfg.channel_mirror is not None:
        train = with_permuted_channels(train, cfg.channel_mirror)
    history: dict[str, Any] = {
        "epoch": [], "train": {}, "val": {}, "kl_weight": [], "lr": [], "time_s": [],
        "best_epoch": None, "stopped_early": False, "config": dataclasses.asdict(cfg),
    }  # fmt: skip
    params = [p for p in model.parameters() if p.requires_grad]
    if not params:
        if hasattr(model, "fit"):
            model.fit(train)
            return history
        raise TrainingError(f"{type(model).__name__} has no trainable parameters")
    lr = cfg.lr if cfg.lr is not None else _DEFAULT_LR[cfg.optimizer]
    opt_cls = torch.optim.Adam if cfg.optimizer == "adam" else torch.optim.Adadelta
    optimizer = opt_cls(params, lr=lr, weight_decay=cfg.weight_decay, foreach=True)  # one op per step for all tensors
    generator = torch.Generator().manual_seed(int(cfg.seed))
    ckpt_dir = Path(checkpoint_dir) if checkpoint_dir is not None else None
    good_state = copy.deepcopy(model.state_dict())
    best_state, best_loss, bad_epochs = None, math.inf, 0

    def fail(message: str) -> None:
        model.load_state_dict(good_state)
        last = ckpt_dir / "last.pt" if ckpt_dir is not None else None
        where = f"; last good checkpoint: {last}" if last is not None and last.exists() else ""
        raise TrainingError(
            f"training {type(model).__name__} stopped: {message}; model restored to the last "
            f"good epoch ({len(history['epoch'])}){where}"
        )

    bar = tqdm(range(cfg.epochs), desc=f"train {type(model).__name__}", disable=not progress)
    for epoch in bar:
        start = time.perf_counter()
        options = cfg.loss_options(epoch)
        for group in optimizer.param_groups:
            group["lr"] = cfg.epoch_lr(lr, epoch)
        model.train()
        terms = _run_epoch(model, train, cfg, options, generator, optimizer, epoch, fail)
        val_terms = {}
        if val is not None:
            model.eval()
            val_gen = torch.Generator().manual_seed(int(cfg.seed) + 1)
            with torch.no_grad():
                val_terms = _run_epoch(model, val, cfg, None, val_gen, None, epoch, fail)
        good_state = copy.deepcopy(model.state_dict())
        history["epoch"].append(epoch + 1)
        history["kl_weight"].append(options.kl_weight)
        history["lr"].append(optimizer.param_groups[0]["lr"])
        history["time_s"].append(time.perf_counter() - start)
        for key, values in (("train", terms), ("val", val_terms)):
            for k, v in values.items():
                history[key].setdefault(k, []).append(v)
        monitor = val_terms.get("loss")
        if ckpt_dir is not None:
            save_checkpoint(model, ckpt_dir / "last.pt", extra={"history": history}, overwrite=True)
        bar.set_postfix(loss=f"{terms['loss']:.3f}", val=f"{monitor:.3f}" if monitor is not None else "-")
        if monitor is None:
            continue
        if monitor < best_loss - cfg.min_delta:
            best_loss, best_state, bad_epochs = monitor, good_state, 0
            history["best_epoch"] = epoch + 1
            if ckpt_dir is not None:
                save_checkpoint(model, ckpt_dir / "best.pt", extra={"history": history}, overwrite=True)
        else:
            bad_epochs += 1
            if cfg.patience is not None and bad_epochs >= cfg.patience:
                history["stopped_early"] = True
                break
    bar.close()
    if best_state is not None and cfg.restore_best:
        model.load_state_dict(best_state)
    model.eval()
    return history
