"""Training, checkpoints and prediction error."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from stubs import StubRepresentation

from haptic_click.evaluate import prediction_error, prediction_errors
from haptic_click.models import ChancePredictor, HapticPOMDP, LSTMPredictor, NonRecurrent
from haptic_click.learn.train import (
    CheckpointError,
    ELBOConfig,
    TrainingError,
    iterate_batches,
    load_checkpoint,
    read_checkpoint,
    save_checkpoint,
    train_elbo,
)

D, A = 6, 3


def make_data(n=8, t=16, seed=0, min_len=6):
    g = torch.Generator().manual_seed(seed)
    lengths = torch.randint(min_len, t + 1, (n,), generator=g)
    lengths[0] = t
    mask = torch.arange(t)[None] < lengths[:, None]
    phase = torch.rand(n, 1, D, generator=g) * 6
    obs = 0.8 * torch.sin(torch.arange(t)[None, :, None] * 0.4 + phase)
    steps = torch.arange(t)[None]
    actions = (steps >= lengths[:, None] // 2).long() + (steps >= lengths[:, None] - 2).long()
    return {
        "obs": torch.where(mask[..., None], obs, 0.0),
        "actions": actions,
        "rewards": torch.randint(-1, 2, (n, t), generator=g),
        "mask": mask,
        "lengths": lengths,
    }


def tiny_pomdp(**kw):
    return HapticPOMDP(D, A, latent_dim=4, hidden_dim=24, action_hidden_dim=4, **kw)


# -- training -----------------------------------------------------------------------


@pytest.mark.parametrize("model", [tiny_pomdp(), LSTMPredictor(D, A, hidden_dim=16)], ids=lambda m: type(m).__name__)
def test_tiny_dataset_is_overfit(model):
    data = make_data(n=4, min_len=16)
    cfg = ELBOConfig(epochs=80, batch_size=4, lr=1e-2, seed=0)
    history = train_elbo(model, data, config=cfg, progress=False)
    loss = history["train"]["loss"]
    assert len(loss) == 80 and history["epoch"][-1] == 80
    assert loss[-1] < 0.5 * loss[0]  # nats per step (ours) / squared error (lstm) at least halved


def test_same_seed_same_curve_and_options_are_honoured():
    train, val = make_data(seed=0), make_data(n=4, seed=1)
    cfg = ELBOConfig(epochs=3, batch_size=3, seed=7, kl_anneal_epochs=3, free_nats=0.1, overshooting=2, grad_clip=5.0)
    runs = [train_elbo(tiny_pomdp(seed=1), train, val, cfg, progress=False) for _ in range(2)]
    assert runs[0]["train"] == runs[1]["train"] and runs[0]["val"] == runs[1]["val"]
    other_cfg = dataclasses.replace(cfg, seed=8)
    other = train_elbo(tiny_pomdp(seed=1), train, val, other_cfg, progress=False)
    assert other["train"]["loss"] != runs[0]["train"]["loss"]
    h = runs[0]
    assert h["kl_weight"] == pytest.approx([1 / 3, 2 / 3, 1.0])
    assert all(v < 0 for v in h["train"]["overshoot_loglik"])  # the multi-step loss is on
    assert all(v == 0 for v in h["val"]["overshoot_loglik"])  # validation is the plain ELBO
    assert h["val"]["loss"] == pytest.approx([-e for e in h["val"]["elbo"]])
    assert max(h["train"]["grad_norm"]) < 1e6


def test_cosine_schedule_lowers_the_step_epoch_by_epoch():
    data = make_data(n=4)
    cfg = ELBOConfig(epochs=4, batch_size=4, lr=1e-2, seed=0, lr_schedule="cosine")
    assert [cfg.epoch_lr(1e-2, e) for e in range(4)] == pytest.approx(
        [1e-2, 0.5e-2 * (1 + 0.5**0.5), 0.5e-2, 0.5e-2 * (1 - 0.5**0.5)]
    )
    cosine = train_elbo(tiny_pomdp(seed=1), data, config=cfg, progress=False)
    assert cosine["lr"] == pytest.approx([cfg.epoch_lr(1e-2, e) for e in range(4)])
    flat = train_elbo(tiny_pomdp(seed=1), data, config=dataclasses.replace(cfg, lr_schedule="constant"), progress=False)
    assert flat["lr"] == [1e-2] * 4
    assert flat["train"]["loss"][0] == cosine["train"]["loss"][0]  # the same first epoch
    assert flat["train"]["loss"][1:] != cosine["train"]["loss"][1:]
    with pytest.raises(ValueError, match="lr_schedule"):
        dataclasses.replace(cfg, lr_schedule="linear").validate()


def test_length_groups_train_on_every_sequence_with_less_padding():
    data = make_data(n=12)
    cfg = ELBOConfig(epochs=1, batch_size=3, seed=0, length_groups=4)
    hist = train_elbo(tiny_pomdp(seed=1), data, config=cfg, progress=False)
    plain = train_elbo(tiny_pomdp(seed=1), data, config=dataclasses.replace(cfg, length_groups=1), progress=False)
    assert math.isfinite(hist["train"]["loss"][0]) and hist["train"]["loss"] != plain["train"]["loss"]
    with pytest.raises(ValueError, match="length_groups"):
        dataclasses.replace(cfg, length_groups=0).validate()


def test_adadelta_and_baselines_train():
    data = make_data()
    for model in (tiny_pomdp(), NonRecurrent(D, A, latent_dim=4, hidden_dim=16)):
        h = train_elbo(model, data, config=ELBOConfig(epochs=2, optimizer="adadelta"), progress=False)
        assert all(math.isfinite(v) for v in h["train"]["loss"])
    chance = ChancePredictor(D)
    train_elbo(chance, data, progress=False)  # no parameters: fit() instead
    assert chance.frames.shape == (int(data["mask"].sum()), D)
    with pytest.raises(ValueError):
        train_elbo(tiny_pomdp(), data, config=ELBOConfig(optimizer="sgd"))


class _Quadratic(StubRepresentation):
    """Toy model: loss (w - target)^2 with target the batch's mean observation."""

    def __init__(self, seed: int = 0):
        super().__init__()
        self.obs_dim, self.n_actions, self.feature_dim = D, A, 1
        self._config = {"seed": seed}
        self.w = torch.nn.Parameter(torch.zeros(()))
        self.calls, self.nan_after = 0, None

    def loss(self, batch, generator=None, options=None):
        self.calls += 1
        loss = (self.w - batch["obs"][batch["mask"]].mean()) ** 2
        if self.nan_after is not None and self.calls > self.nan_after:
            loss = loss * float("nan")
        return loss, {}


def _const(value, n=4, t=5):
    return {
        "obs": torch.full((n, t, D), float(value)),
        "actions": torch.zeros(n, t, dtype=torch.long),
        "rewards": torch.zeros(n, t, dtype=torch.long),
        "mask": torch.ones(n, t, dtype=torch.bool),
    }


def test_early_stopping_keeps_the_best_weights(tmp_path):
    model = _Quadratic()
    cfg = ELBOConfig(epochs=50, batch_size=4, lr=0.1, patience=3)
    h = train_elbo(model, _const(1.0), _const(-1.0), cfg, progress=False, checkpoint_dir=tmp_path)
    assert h["stopped_early"] and h["best_epoch"] == 1 and len(h["epoch"]) == 4
    best = read_checkpoint(tmp_path / "best.pt")
    assert torch.equal(best["state_dict"]["w"], model.w.detach())
    assert best["extra"]["history"]["epoch"] == [1]
    assert read_checkpoint(tmp_path / "last.pt")["extra"]["history"]["epoch"] == [1, 2, 3, 4]


def test_nan_loss_raises_and_keeps_the_last_good_checkpoint(tmp_path):
    model = _Quadratic()
    model.nan_after = 2  # one batch per epoch: epochs 1-2 fine, epoch 3 NaN
    cfg = ELBOConfig(epochs=10, batch_size=4, lr=0.1)
    with pytest.raises(TrainingError, match="training loss is nan at epoch 3.*last.pt"):
        train_elbo(model, _const(1.0), config=cfg, progress=False, checkpoint_dir=tmp_path)
    last = read_checkpoint(tmp_path / "last.pt")
    assert last["extra"]["history"]["epoch"] == [1, 2]
    assert torch.equal(last["state_dict"]["w"], model.w.detach())  # model restored too
    assert not list(tmp_path.glob("*.tmp"))


# -- checkpoints ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "model",
    [tiny_pomdp(reward_head="gaussian"), NonRecurrent(D, A, hidden_dim=8), LSTMPredictor(D, A, hidden_dim=8)],
    ids=lambda m: type(m).__name__,
)
def test_checkpoint_round_trip(model, tmp_path):
    data = make_data()
    path = save_checkpoint(model, tmp_path / "m.pt", extra={"note": "x", "tuple": (1, 2)})
    loaded = load_checkpoint(path, expect_class=type(model), expect_config=model.config)
    assert type(loaded) is type(model) and loaded.config == model.config
    for key, value in model.state_dict().items():
        assert torch.equal(loaded.state_dict()[key], value)
    with torch.no_grad():
        torch.testing.assert_close(
            loaded.predict(data["obs"], data["actions"], (2,))[2], model.predict(data["obs"], data["actions"], (2,))[2]
        )
    assert read_checkpoint(path)["extra"] == {"note": "x", "tuple": [1, 2]}
    with pytest.raises(FileExistsError):
        save_checkpoint(model, path)
    save_checkpoint(model, path, overwrite=True)
    assert not list(tmp_path.glob("*.tmp"))


def test_checkpoint_errors(tmp_path):
    model = tiny_pomdp()
    path = save_checkpoint(model, tmp_path / "m.pt")
    with pytest.raises(CheckpointError, match="holds a HapticPOMDP, expected a LSTMPredictor"):
        load_checkpoint(path, expect_class=LSTMPredictor)
    with pytest.raises(CheckpointError, match="another configuration: latent_dim=4 .expected 8"):
        load_checkpoint(path, expect_config={"latent_dim": 8})
    raw = path.read_bytes()
    for i, junk in enumerate((raw[: len(raw) // 2], b"not a checkpoint", raw[:100] + bytes(200) + raw[300:])):
        bad = tmp_path / f"bad{i}.pt"
        bad.write_bytes(junk)
        with pytest.raises(CheckpointError, match="not a readable checkpoint"):
            load_checkpoint(bad)
    payload = read_checkpoint(path)
    torch.save({**payload, "schema_version": 99}, tmp_path / "future.pt")
    with pytest.raises(CheckpointError, match="schema 99"):
        load_checkpoint(tmp_path / "future.pt")
    torch.save({**payload, "config": {**payload["config"], "hidden_dim": 8}}, tmp_path / "shape.pt")
    with pytest.raises(CheckpointError, match="do not fit HapticPOMDP"):
        load_checkpoint(tmp_path / "shape.pt")
    torch.save({"weights": 1}, tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match="not a haptic_click checkpoint"):
        load_checkpoint(tmp_path / "foreign.pt")
    with pytest.raises(FileNotFoundError):
        load_checkpoint(tmp_path / "missing.pt")
    with pytest.raises(CheckpointError, match="JSON"):
        save_checkpoint(model, tmp_path / "x.pt", extra={"a": object()})


# -- prediction error -----------------------------------------------------------------


class _Oracle(StubRepresentation):
    """Predicts the true future frame (zeros where it is unknown)."""

    def __init__(self, future):
        super().__init__()
        self.future, self.obs_dim, self.n_actions, self.feature_dim = future, D, A, 0

    def predict(self, obs, actions, horizons=(1, 5, 10), generator=None):
        t = obs.shape[1]
        out = {}
        for h in horizons:
            shifted = torch.zeros_like(obs)
            if h < t:
                shifted[:, : t - h] = obs[:, h:]
            out[h] = shifted
        return out


def test_prediction_error_shapes_and_perfect_predictor():
    data = make_data(n=7, t=16)
    horizons = (1, 5, 10, 40)
    errs = prediction_errors(_Oracle(None), data, horizons, batch_size=3)
    lengths = data["mask"].sum(1).numpy()
    for h in horizons:
        assert errs[h].shape == (int(np.clip(lengths - h, 0, None).sum()),)
    result = prediction_error(_Oracle(None), data, horizons, batch_size=3)
    assert result[1] == (0.0, 0.0) and result[10] == (0.0, 0.0)
    assert all(math.isnan(v) for v in result[40])  # no sequence is long enough
    chance = ChancePredictor(D).fit(data)
    a, b = prediction_error(chance, data), prediction_error(chance, data)
    assert a == b and a[1][0] > 0 and set(a) == {1, 5, 10}
    model = tiny_pomdp()
    res = prediction_error(model, data, batch_size=4)
    assert all(math.isfinite(m) and s >= 0 for m, s in res.values()) and model.training


def test_iterate_batches_trims_and_covers():
    data = make_data(n=7)
    batches = list(iterate_batches(data, 3, shuffle=True, seed=1))
    assert [len(b["lengths"]) for b in batches] == [3, 3, 1]
    assert sum(int(b["mask"].sum()) for b in batches) == int(data["mask"].sum())
    for b in batches:
        assert b["obs"].shape[1] == int(b["lengths"].max())


def test_works_with_haptic_dataset():
    data_mod = pytest.importorskip("haptic_click.data")
    d = make_data(n=6)
    lengths = d["lengths"].numpy()
    ds = data_mod.HapticDataset.from_arrays(
        [d["obs"][i, : lengths[i]].numpy() for i in range(6)],
        [d["actions"][i, : lengths[i]].numpy() for i in range(6)],
        rewards=[d["rewards"][i, : lengths[i]].numpy().astype(np.int8) for i in range(6)],
    )
    model = tiny_pomdp()
    h = train_elbo(model, ds, ds, ELBOConfig(epochs=2, batch_size=4), progress=False)
    assert len(h["val"]["elbo"]) == 2
    assert set(prediction_error(model, ds, (1, 3))) == {1, 3}


# -- swap_halves: each sequence also as the other fingertip felt it ----------------------------------
def _dataset(n=6, seed=0):
    from haptic_click.data import HapticDataset

    b = make_data(n=n, seed=seed)
    return HapticDataset(
        b["obs"].numpy(), b["actions"].numpy(), b["rewards"].numpy(), b["lengths"].numpy(), np.zeros(n, bool)
    )


def test_with_swapped_halves_adds_each_sequence_with_its_halves_exchanged():
    from haptic_click.learn.train import with_swapped_halves

    ds = _dataset()
    both = with_swapped_halves(ds)
    n, h = len(ds), D // 2
    assert len(both) == 2 * n
    np.testing.assert_array_equal(both.obs[:n], ds.obs)
    np.testing.assert_array_equal(both.obs[n:, :, :h], ds.obs[..., h:])
    np.testing.assert_array_equal(both.obs[n:, :, h:], ds.obs[..., :h])
    for field in ("actions", "rewards", "lengths"):
        np.testing.assert_array_equal(getattr(both, field)[n:], getattr(ds, field))
    assert not np.shares_memory(both.obs, ds.obs)
    with pytest.raises(ValueError, match="even observation width"):
        odd = ds.subset(np.arange(n))
        odd.obs = odd.obs[..., :5]
        with_swapped_halves(odd)
    with pytest.raises(ValueError, match="HapticDataset"):
        with_swapped_halves(make_data())


def test_swap_halves_trains_on_the_doubled_set_and_leaves_validation_alone():
    """The option is exactly training on `with_swapped_halves(train)`, with the same validation curve's data."""
    from haptic_click.learn.train import with_swapped_halves

    train, val = _dataset(seed=0), _dataset(n=4, seed=1)
    cfg = ELBOConfig(epochs=2, batch_size=4, seed=3)
    a = train_elbo(tiny_pomdp(seed=1), train, val, dataclasses.replace(cfg, swap_halves=True), progress=False)
    b = train_elbo(tiny_pomdp(seed=1), with_swapped_halves(train), val, cfg, progress=False)
    plain = train_elbo(tiny_pomdp(seed=1), train, val, cfg, progress=False)
    assert a["train"] == b["train"] and a["val"] == b["val"]
    assert a["train"]["loss"] != plain["train"]["loss"]
    with pytest.raises(ValueError, match="HapticDataset"):
        train_elbo(tiny_pomdp(seed=1), make_data(), None, dataclasses.replace(cfg, swap_halves=True), progress=False)


def test_reproduce_turns_swap_halves_on_for_ours_only():
    from haptic_click.reproduce import ReproduceConfig

    for quick, (ours_epochs, epochs) in ((False, (4, 10)), (True, (2, 5))):  # quick: half the steps
        cfg = ReproduceConfig.preset(quick)
        assert cfg.ours_swap_halves and cfg.ours_elbo(0).swap_halves and not cfg.elbo.swap_halves
        assert cfg.ours_elbo(0).epochs == cfg.ours_epochs == ours_epochs and cfg.elbo.epochs == epochs
        assert cfg.ours_mirror
        assert cfg.ours_elbo(0).batch_size == cfg.ours_batch_size == 16 and cfg.elbo.batch_size == 32
        assert cfg.data_episodes == 800  # four times the standard 200 + 200: the steps of 16 and 40 epochs
    off = ReproduceConfig()  # your own recordings: their halves need not be two arrays
    assert not off.ours_elbo(0).swap_halves and off.ours_elbo(0).epochs == off.elbo.epochs
    assert off.ours_elbo(0).batch_size == off.elbo.batch_size


def test_preset_epochs_keep_the_gradient_steps_of_the_standard_data():
    """The presets' epochs over N successes and failures take the steps of 40 (ours 16) over 200 + 200,
    rounded, never below one; the standard data (None) keeps them as they are."""
    from haptic_click.reproduce import ReproduceConfig
    from haptic_click.reproduce.config import steps_of

    assert [steps_of(40, n) for n in (None, 200, 400, 800, 1600, 10_000)] == [40, 40, 20, 10, 5, 1]
    assert [steps_of(12, n) for n in (100, 800, 1600)] == [24, 3, 2]  # 1.5 rounds to the even 2
    for n, (epochs, ours) in {None: (40, 16), 200: (40, 16), 400: (20, 8), 1600: (5, 2)}.items():
        cfg = ReproduceConfig.preset(False, data_episodes=n)
        assert (cfg.data_episodes, cfg.elbo.epochs, cfg.ours_epochs, cfg.ours_elbo(0).epochs) == (n, epochs, ours, ours)
    given = ReproduceConfig.preset(True, data_episodes=400, ours_epochs=7)  # an explicit override wins
    assert given.ours_epochs == 7 and given.elbo.epochs == 10
    quick = ReproduceConfig.preset(True)  # the quick preset: half the full run's steps, 50 Q iterations
    assert (quick.elbo.epochs, quick.ours_epochs, quick.q.iterations, quick.q_paper.iterations) == (5, 2, 50, 50)
    full = ReproduceConfig.preset(False)
    assert dataclasses.replace(quick.q, iterations=full.q.iterations) == full.q  # otherwise the full run's Q


def test_gain_jitter_multiplies_each_sequence_and_channel_by_one_gain_in_range():
    from haptic_click.learn.train import gain_jitter

    batch = make_data()
    out = gain_jitter(batch, 0.2, torch.Generator().manual_seed(0))
    assert out["obs"] is not batch["obs"] and out["actions"] is batch["actions"] and out["mask"] is batch["mask"]
    valid = batch["mask"][..., None].expand_as(batch["obs"]) & (batch["obs"].abs() > 1e-3)
    ratio = torch.where(valid, out["obs"] / batch["obs"].where(valid, torch.ones(())), torch.nan)
    per_channel = ratio.nanmean(1)  # [B, D]: one gain per sequence and channel
    assert torch.allclose(ratio[valid], per_channel[:, None].expand_as(ratio)[valid], atol=1e-5)
    assert per_channel.min() >= 0.8 - 1e-6 and per_channel.max() <= 1.2 + 1e-6
    assert per_channel.std() > 0.05  # the gains differ between sequences and channels
    again = gain_jitter(batch, 0.2, torch.Generator().manual_seed(0))
    assert torch.equal(again["obs"], out["obs"])
    assert torch.equal(out["obs"][~batch["mask"]], batch["obs"][~batch["mask"]])  # padding stays zero


def test_augment_gain_changes_training_only_and_is_validated():
    from haptic_click.learn.train import _run_epoch

    train, val = _dataset(seed=0), _dataset(n=4, seed=1)
    cfg = ELBOConfig(epochs=2, batch_size=4, seed=3)
    plain = train_elbo(tiny_pomdp(seed=1), train, val, cfg, progress=False)
    jit = dataclasses.replace(cfg, augment_gain=0.15)
    a = train_elbo(tiny_pomdp(seed=1), train, val, jit, progress=False)
    b = train_elbo(tiny_pomdp(seed=1), train, val, jit, progress=False)
    assert a["train"] == b["train"] and a["val"] == b["val"]  # deterministic for a seed
    assert a["train"]["loss"][0] != plain["train"]["loss"][0]
    model = tiny_pomdp(seed=1)
    one = train_elbo(model, train, val, dataclasses.replace(jit, epochs=1), progress=False)
    with torch.no_grad():  # the validation curve is the trained model's loss on the recorded frames
        again = _run_epoch(model.eval(), val, jit, None, torch.Generator().manual_seed(jit.seed + 1))
    assert again["loss"] == one["val"]["loss"][0]
    for bad in (-0.1, 1.0):
        with pytest.raises(ValueError, match="augment_gain"):
            dataclasses.replace(cfg, augment_gain=bad).validate()


def test_channel_mirror_trains_on_the_permuted_copies_after_the_swap():
    from haptic_click.learn.train import with_permuted_channels, with_swapped_halves

    train, val = _dataset(seed=0), _dataset(n=4, seed=1)
    perm = (0, 2, 1, 3, 5, 4)
    both = with_permuted_channels(with_swapped_halves(train), perm)
    n = len(train)
    assert len(both) == 4 * n
    np.testing.assert_array_equal(both.obs[2 * n : 3 * n], train.obs[..., list(perm)])
    np.testing.assert_array_equal(both.obs[3 * n :], with_swapped_halves(train).obs[n:][..., list(perm)])
    cfg = ELBOConfig(epochs=2, batch_size=4, seed=3, swap_halves=True, channel_mirror=perm)
    a = train_elbo(tiny_pomdp(seed=1), train, val, cfg, progress=False)
    plain = dataclasses.replace(cfg, swap_halves=False, channel_mirror=None)
    b = train_elbo(tiny_pomdp(seed=1), both, val, plain, progress=False)
    assert a["train"] == b["train"] and a["val"] == b["val"]
    with pytest.raises(ValueError, match="permutation"):
        dataclasses.replace(cfg, channel_mirror=(0, 0, 1, 2, 3, 4)).validate()
    with pytest.raises(ValueError, match="4 channels permuted, the data have 6"):
        with_permuted_channels(train, (1, 0, 3, 2))
    with pytest.raises(ValueError, match="HapticDataset"):
        with_permuted_channels(make_data(), perm)


def test_reproduce_ours_mirror_is_the_fingertips_midline_permutation_on_knobs_that_turn_both_ways():
    from haptic_click.reproduce import ReproduceConfig
    from haptic_click.sim.fingertip import MIRROR_Z
    from haptic_click.sim.knobs import KNOBS

    assert [k for k, spec in KNOBS.items() if spec.turns_both_ways] == ["stirrer", "speaker"]
    on = dataclasses.replace(ReproduceConfig.preset(True), ours_mirror=True)
    for knob in ("stirrer", "speaker"):
        assert on.ours_elbo(0, knob).channel_mirror == tuple(MIRROR_Z.tolist())
    assert on.ours_elbo(0, "fan").channel_mirror is None  # the fan always turns one way
    assert on.ours_elbo(0).channel_mirror is None  # data not of a knob: your own recordings
    assert on.elbo.channel_mirror is None  # the other representations train on the recorded sequences
    off = dataclasses.replace(on, ours_mirror=False)
    assert off.ours_elbo(0, "speaker").channel_mirror is None
