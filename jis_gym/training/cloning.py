"""Behaviour cloning of the searched demonstrations into a footstep-residual policy.

The demonstrations (:mod:`jis_gym.training.demonstrations`) say, for episodes of the
task's distribution, what to do: nothing where the base planner walks, a held action over
the hold window where one saves the push. A deterministic MLP is fitted to them by
weighted least squares on its ``tanh`` output:

* **the samples**: every decision of the episodes that walk (label zero) or are saved (zero,
  the saving action over the hold window, zero again), and the decisions before the hold
  of the episodes that no action saves (what follows a push nobody saves teaches nothing);
* **the weights**: the samples in the hold window of a saved episode have as much weight
  in all as the others times ``react_weight``, so that the rare pushes that need an action
  are not drowned by the walking that needs none (nor, in a second round, the pushes on
  which a first fit acts and should not, saved by the zero action); with
  ``zero_react_weight``, the hold windows saved by the zero action get that share apart,
  and ``react_weight`` is the share of those saved by a non-zero action alone (a
  "do not act here" label can be weighed up without weighing up every corner);
* **masked inputs**: the observation's ``previous_action`` and ``residual`` entries are
  normalised to zero (mean 0, variance 1e16), so the policy cannot copy its last action
  (a demonstration's action changes twice per episode, and a copy would be right at every
  other decision: the causal confusion of imitation learning, de Haan et al. 2019);
* **mirrored samples**: with ``mirror`` the training samples are doubled by their mirror
  images in the sagittal plane (:func:`~jis_gym.envs.observation.mirror_map`,
  :func:`~jis_gym.envs.action.mirror_action`): a push from the left in left support
  teaches the push from the right in right support, as symmetry augmentation does in
  locomotion learning (Mittal et al. 2024). HRP-4 and the task's gaits are symmetric;
  the unpushed standard gait's observation one step later is its mirror image to within
  18 % of each entry's range (``tests/test_cloning.py``);
* **validation**: a fraction of the episodes (by seed) is held out; the fit stops at the
  epoch of the least validation loss (``select="validation"``), or runs a set number of
  epochs and keeps the last (``"last"``): the validation loss is dominated by the held-out
  hold windows, which it barely learns to predict, so it is flat within its noise after
  the first epochs, and its minimum can fall on any of them;
* **an ensemble**: with ``members`` > 1, as many networks are fitted on the same samples,
  split and normalisation from different initial weights and batch orders, and the policy
  acts with the mean of their actions (a deep ensemble, Lakshminarayanan et al. 2017):
  where the demonstrations say little, the members disagree and their mean is near zero,
  the base planner's plan.
* **the nearest demonstrated action**: with ``nearest_label``, each component of the
  (mean) action is rounded to the nearest value the labels take (``-1, 0, 1`` for the
  search's corners; :attr:`Policy.action_levels`). A least-squares fit where the labels
  disagree, zero for a push the base walks and a corner for a like one it does not, puts
  out their blend, a small action that no demonstration took; rounded, the policy takes
  the demonstrated action its fit is closest to, and exactly zero where that is zero.
* **a dead zone**: with ``action_deadzone``, each component of the (mean) action below it
  in magnitude is zero and the others are kept (:attr:`Policy.action_deadzone`): the
  blend's small hedge is not applied, but where the fit commits it acts with its own
  magnitude, not a corner's. With ``deadzone_mode="action"`` the test is on the whole
  action: it is zero when every component is below the dead zone, and kept whole when one
  is not.

The result is a :class:`~jis_gym.training.policy.Policy` (``squash="tanh"``, ReLU hidden
layers), saved and loaded as every exported policy is.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from jis_gym.training.demonstrations import Demonstration
from jis_gym.training.policy import Policy, checked_action_deadzone, checked_deadzone_mode

__all__ = ["CloningConfig", "Dataset", "build_dataset", "fit_policy"]

#: Variance given to a masked input: its normalised value is ~1e-8 of its raw one.
_MASKED_VAR = 1e16


@dataclass(frozen=True, kw_only=True)
class CloningConfig:
    """How the policy is fitted.

    Attributes:
        hidden: hidden layer widths (ReLU), each >= 1.
        epochs: passes over the training samples, >= 1.
        batch_size: samples per gradient step, >= 1.
        learning_rate: Adam's step size, > 0.
        weight_decay: Adam's L2 weight decay, >= 0.
        react_weight: the saved hold windows' total weight over the others', > 0.
        zero_react_weight: None, the zero action's saved hold windows are among
            ``react_weight``'s; a value > 0, their own total weight over the others'
            (``react_weight`` is then the non-zero actions' windows' alone).
        masked: observation entries normalised to zero (names of the observation layout).
        validation_fraction: the share of episodes held out, in [0, 0.9].
        patience: stop after this many epochs without a lower validation loss, >= 1.
        select: the epoch kept: ``"validation"``, that of the least validation loss (early
            stopping with ``patience``); ``"last"``, the last of ``epochs``.
        mirror: add the training samples' mirror images (module docstring).
        members: networks fitted and averaged (module docstring), >= 1.
        nearest_label: act with the nearest value the labels take, per component (module
            docstring).
        action_deadzone: act with zero where a component is below this in magnitude
            (module docstring), in [0, 1); None: no dead zone.
        deadzone_mode: ``"component"`` or ``"action"`` (:attr:`Policy.deadzone_mode`).
        seed: of the split, the initial weights and the batches (member ``m``'s weights
            from ``seed + m``).
    """

    hidden: tuple[int, ...] = (256, 256)
    epochs: int = 300
    batch_size: int = 512
    learning_rate: float = 1e-3
    weight_decay: float = 1e-5
    react_weight: float = 0.5
    zero_react_weight: float | None = None
    masked: tuple[str, ...] = ("previous_action", "residual")
    validation_fraction: float = 0.2
    patience: int = 50
    select: str = "validation"
    mirror: bool = True
    members: int = 1
    nearest_label: bool = False
    action_deadzone: float | None = None
    deadzone_mode: str = "component"
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", tuple(self.hidden))
        object.__setattr__(self, "masked", tuple(self.masked))
        ints = (("epochs", self.epochs), ("batch_size", self.batch_size),
                ("patience", self.patience), ("members", self.members),
                ("seed", self.seed))  # fmt: skip
        for name, value in ints + tuple(("hidden", h) for h in self.hidden):
            low = 0 if name == "seed" else 1
            if not (isinstance(value, int) and value >= low):
                raise ValueError(f"cloning {name} must be an integer >= {low}, got {value!r}")
        positive = (("learning_rate", self.learning_rate), ("react_weight", self.react_weight))
        if self.zero_react_weight is not None:
            positive += (("zero_react_weight", self.zero_react_weight),)
        for name, value in positive:
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"cloning {name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.weight_decay) and self.weight_decay >= 0):
            raise ValueError(f"cloning weight_decay must be >= 0, got {self.weight_decay!r}")
        if self.select not in ("validation", "last"):
            raise ValueError(f"cloning select must be 'validation' or 'last', got {self.select!r}")
        for name in ("mirror", "nearest_label"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"cloning {name} must be true or false, "
                                 f"got {getattr(self, name)!r}")  # fmt: skip
        object.__setattr__(self, "action_deadzone",
                           checked_action_deadzone(self.action_deadzone, "cloning"))  # fmt: skip
        object.__setattr__(self, "deadzone_mode",
                           checked_deadzone_mode(self.deadzone_mode, "cloning"))  # fmt: skip
        if not 0.0 <= self.validation_fraction <= 0.9:
            raise ValueError("cloning validation_fraction must be in [0, 0.9], "
                             f"got {self.validation_fraction!r}")  # fmt: skip


@dataclass(frozen=True)
class Dataset:
    """Samples of the demonstrations: observations, labels, weights, the episode of each,
    whether it lies in a hold window, and whether that window was saved by the zero action."""

    observations: np.ndarray
    actions: np.ndarray
    weights: np.ndarray
    episode: np.ndarray
    react: np.ndarray
    react_zero: np.ndarray


def build_dataset(
    demos: Sequence[Demonstration], react_weight: float, zero_react_weight: float | None = None,
) -> Dataset:
    """The samples and weights of the module docstring."""
    obs, act, ep, react, by_zero = [], [], [], [], []
    for d in demos:
        start = d.hold_window_s[0]
        if d.outcome == "unsaved":
            before = d.times_s < start - 1e-9
            keep = before if math.isfinite(start) else np.zeros(len(d.times_s), dtype=bool)
        else:
            keep = np.ones(len(d.times_s), dtype=bool)
        end = d.hold_window_s[1]
        in_hold = (d.outcome == "saved") & (d.times_s >= start - 1e-9) & (d.times_s < end - 1e-9)
        obs.append(d.observations[keep])
        act.append(d.actions[keep])
        ep.append(np.full(int(keep.sum()), d.seed))
        react.append(in_hold[keep])
        by_zero.append(in_hold[keep] & (not np.any(d.action)))
    if not obs or sum(len(o) for o in obs) == 0:
        raise ValueError("no samples in the demonstrations")
    observations, actions = np.concatenate(obs), np.concatenate(act)
    react_mask, zero_mask = np.concatenate(react), np.concatenate(by_zero)
    weights = np.ones(len(actions))
    n_other = int((~react_mask).sum())
    shares = ((react_mask, react_weight),) if zero_react_weight is None else (
        (react_mask & ~zero_mask, react_weight), (zero_mask, zero_react_weight))  # fmt: skip
    for mask, share in shares:
        if mask.any() and n_other:
            weights[mask] = share * n_other / mask.sum()
    return Dataset(observations, actions, weights / weights.mean(), np.concatenate(ep),
                   react_mask, zero_mask)  # fmt: skip


def _normalisation(x: np.ndarray, slices: dict[str, slice], masked: Sequence[str]):
    mean, var = x.mean(axis=0), x.var(axis=0)
    var = np.maximum(var, 1e-6)
    for name in masked:
        if name not in slices:
            raise ValueError(f"cloning masked: no observation entry {name!r}; "
                             f"valid: {sorted(slices)}")  # fmt: skip
        mean[slices[name]] = 0.0
        var[slices[name]] = _MASKED_VAR
    return mean, var


def fit_policy(
    demos: Sequence[Demonstration], config: CloningConfig, observation_slices: dict[str, slice],
    *, metadata: dict[str, Any] | None = None, log=print,
) -> tuple[Policy, dict[str, Any]]:
    """Fit the policy (module docstring); (policy, the fit's record: sample counts, losses,
    the validation errors in and out of the hold windows). The record's epochs and losses
    are the first member's; with ``members`` > 1, ``member_fits`` has each member's."""
    import torch

    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    data = build_dataset(demos, config.react_weight, config.zero_react_weight)
    seeds = np.unique(data.episode)
    held_out = rng.permutation(seeds)[: int(round(config.validation_fraction * len(seeds)))]
    val = np.isin(data.episode, held_out)
    clip_obs, eps = 10.0, 1e-8

    observations, actions, weights = data.observations, data.actions, data.weights
    train_idx = np.flatnonzero(~val)
    if config.mirror:  # the mirror images of the training samples, appended
        from jis_gym.envs.action import mirror_action
        from jis_gym.envs.observation import mirror_map

        perm, sign = mirror_map(observation_slices)
        observations = np.concatenate([observations, observations[train_idx][:, perm] * sign])
        actions = np.concatenate([actions, mirror_action(actions[train_idx])])
        weights = np.concatenate([weights, weights[train_idx]])
        train_idx = np.concatenate([train_idx, len(data.actions) + np.arange(len(train_idx))])
    mean, var = _normalisation(observations[train_idx], observation_slices, config.masked)
    samples = _Samples(
        x=torch.as_tensor(np.clip((observations - mean) / np.sqrt(var + eps), -clip_obs,
                                  clip_obs), dtype=torch.float32),
        y=torch.as_tensor(actions, dtype=torch.float32),
        w=torch.as_tensor(weights, dtype=torch.float32),
        train_idx=train_idx, val_idx=torch.as_tensor(np.flatnonzero(val)),
    )  # fmt: skip
    layers, fits = [], []
    for m in range(config.members):
        torch.manual_seed(config.seed + m)
        member_rng = rng if m == 0 else np.random.default_rng((config.seed, m))
        tag = "cloning" if config.members == 1 else f"cloning member {m}"
        member_layers, fit = _fit_network(samples, config, member_rng, log=log, tag=tag)
        layers.append(member_layers)
        fits.append(fit)
    if config.members == 1:
        weights_, biases = layers[0]
    else:  # each layer's arrays stacked over the members: (members, out, in), (members, out)
        weights_ = tuple(np.stack(w) for w in zip(*(w for w, _ in layers), strict=True))
        biases = tuple(np.stack(b) for b in zip(*(b for _, b in layers), strict=True))
    policy = Policy(
        weights=weights_, biases=biases, activations=("relu",) * len(config.hidden),
        squash="tanh", obs_mean=mean, obs_var=var, clip_obs=clip_obs, epsilon=eps,
        action_levels=tuple(np.unique(data.actions)) if config.nearest_label else None,
        action_deadzone=config.action_deadzone, deadzone_mode=config.deadzone_mode,
        metadata={"algo": "bc", **(metadata or {}), "cloning": asdict(config)},
    )  # fmt: skip
    record = {
        "samples": int(len(samples.y)), "hold_samples": int(data.react.sum()),
        "zero_hold_samples": int(data.react_zero.sum()),
        "episodes": int(len(seeds)), "validation_episodes": int(len(held_out)), **fits[0],
        **_errors(policy, data, val),
    }  # fmt: skip
    if config.members > 1:
        record["member_fits"] = [
            {k: f[k] for k in ("epochs", "best_epoch", "best_validation_loss")} for f in fits
        ]
    return policy, record


@dataclass(frozen=True)
class _Samples:
    """The fit's tensors: normalised observations, labels, weights; the training samples'
    indices (numpy, for the batches) and the validation samples' (torch)."""

    x: Any
    y: Any
    w: Any
    train_idx: np.ndarray
    val_idx: Any


def _fit_network(samples: _Samples, config: CloningConfig, rng: np.random.Generator, *,
                 log, tag: str) -> tuple[tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]],
                                         dict[str, Any]]:  # fmt: skip
    """One MLP fitted by weighted least squares on its ``tanh`` output (Adam, minibatches
    drawn by ``rng``; torch's global seed sets the initial weights); its layers' (weights,
    biases) and the record of its epochs."""
    import torch
    from torch import nn

    x, y, w, train_idx, val_t = samples.x, samples.y, samples.w, samples.train_idx, samples.val_idx
    sizes = (x.shape[1], *config.hidden, y.shape[1])
    layers: list[nn.Module] = []
    for k in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[k], sizes[k + 1]))
        if k < len(sizes) - 2:
            layers.append(nn.ReLU())
    net = nn.Sequential(*layers)
    optimiser = torch.optim.Adam(net.parameters(), lr=config.learning_rate,
                                 weight_decay=config.weight_decay)  # fmt: skip

    def loss_of(idx) -> torch.Tensor:
        err = (torch.tanh(net(x[idx])) - y[idx]) ** 2
        return (w[idx] * err.mean(dim=1)).sum() / w[idx].sum()

    best = (math.inf, None, -1)
    history = []
    for epoch in range(config.epochs):
        net.train()
        for batch in np.array_split(rng.permutation(train_idx),
                                    max(len(train_idx) // config.batch_size, 1)):  # fmt: skip
            optimiser.zero_grad()
            loss = loss_of(torch.as_tensor(batch))
            loss.backward()
            optimiser.step()
        with torch.no_grad():
            net.eval()
            train_loss = float(loss_of(torch.as_tensor(train_idx)))
            val_loss = float(loss_of(val_t)) if len(val_t) else train_loss
        history.append((train_loss, val_loss))
        if config.select == "last" or val_loss < best[0]:
            best = (val_loss, [p.detach().clone() for p in net.parameters()], epoch)
        elif epoch - best[2] >= config.patience:
            break
        if log is not None and epoch % 25 == 0:
            log(f"{tag}: epoch {epoch}: train loss {train_loss:.4f}, validation {val_loss:.4f}")
    with torch.no_grad():
        for p, q in zip(net.parameters(), best[1], strict=True):
            p.copy_(q)
    linears = [m for m in net if isinstance(m, nn.Linear)]
    arrays = (tuple(m.weight.detach().numpy().astype(np.float64) for m in linears),
              tuple(m.bias.detach().numpy().astype(np.float64) for m in linears))  # fmt: skip
    record = {
        "epochs": len(history), "best_epoch": best[2], "best_validation_loss": best[0],
        "loss_history": {"train": [round(a, 6) for a, _ in history],
                         "validation": [round(b, 6) for _, b in history]},
    }  # fmt: skip
    return arrays, record


def _errors(policy: Policy, data: Dataset, val: np.ndarray) -> dict[str, float]:
    """Validation errors: the mean absolute action where the label is zero, and, in the
    hold windows, the share of components with the label's sign (of non-zero labels)."""
    out: dict[str, float] = {}
    for name, part in (("train", ~val), ("validation", val)):
        if not part.any():
            continue
        pred = policy(data.observations[part])
        label, react = data.actions[part], data.react[part]
        out[f"{name}_zero_mean_abs"] = float(np.abs(pred[~react]).mean()) if (~react).any() else 0.0
        nz = label[react] != 0
        if nz.any():
            out[f"{name}_hold_sign_agreement"] = float(
                (np.sign(pred[react][nz]) == np.sign(label[react][nz])).mean()
            )
    return out


def train_cloning(cfg) -> dict[str, Any]:
    """``jis-train --algo bc``: search the demonstrations of the file's ``n_episodes``
    episodes into ``<out>/demonstrations`` (resumable; ``n_envs`` worker processes), fit
    the policy; with ``refine_episodes``, ``refine_rounds`` rounds of DAgger (Ross et al.
    2011) follow: round ``r`` saves the last fit as ``<out>/policy_round{r-1}`` (a resumed
    run loads it), searches where it falls on ``refine_episodes`` further episodes (the
    seeds after the last round's, into ``<out>/demonstrations-round{r}``, the zero action
    tried first, from the policy's own state) and fits again on all rounds, for as many
    epochs as the first fit kept (``select="last"``); write ``<out>/policy_final`` and
    ``<out>/training.json``.

    The file's entry: ``n_episodes``, ``n_envs``, ``refine_episodes`` (default 0),
    ``refine_rounds`` (default 1; used with ``refine_episodes``), ``search`` (fields of
    :class:`~jis_gym.training.demonstrations.SearchConfig` but the env) and ``cloning``
    (fields of :class:`CloningConfig` but the seed, which is ``--seed``).
    """
    import time

    import gymnasium as gym

    from jis_gym.training.demonstrations import SearchConfig, collect, outcome_counts
    from jis_gym.training.train import append_wall, run_record

    entry = dict(cfg.entry)
    keys = {"n_episodes", "n_envs", "refine_episodes", "refine_rounds", "search", "cloning"}
    unknown = set(entry) - keys
    if unknown:
        raise ValueError(f"{cfg.hyperparams_path}: unknown keys for --algo bc: {sorted(unknown)}"
                         f"; valid: {sorted(keys)}")  # fmt: skip
    refine, rounds = entry.get("refine_episodes", 0), entry.get("refine_rounds", 1)
    for name, value, low in (("refine_episodes", refine, 0), ("refine_rounds", rounds, 1)):
        if not (isinstance(value, int) and not isinstance(value, bool) and value >= low):
            raise ValueError(f"{cfg.hyperparams_path}: {name} must be an integer >= {low}, "
                             f"got {value!r}")  # fmt: skip
    search = SearchConfig(env_id=cfg.env_id, env_kwargs=cfg.env_kwargs, **entry.get("search", {}))
    cloning = CloningConfig(**entry.get("cloning", {}), seed=cfg.seed)
    t0 = time.perf_counter()
    seeds = range(cfg.timesteps)  # n_episodes
    demos = collect(cfg.out / "demonstrations", seeds, search, workers=cfg.n_envs,
                    progress=cfg.progress)  # fmt: skip
    counts = outcome_counts(demos)
    print(f"jis-train: demonstrations {counts}")
    env = gym.make(cfg.env_id, **cfg.env_kwargs)
    slices = dict(env.unwrapped.observation_slices)
    env.close()
    record = run_record(cfg, len(demos)) | {"unit": "episodes", "demonstrations": counts}
    first = cfg.out / "policy_round0"
    if refine and first.with_suffix(".json").is_file():  # a resumed run: the same fit
        policy = Policy.load(first)
        fit = policy.metadata["fit"]
    else:
        policy, fit = fit_policy(demos, cloning, slices, metadata=record)
        if refine:
            dataclasses.replace(policy, metadata=policy.metadata | {"fit": fit}).save(first)
    if refine:
        zero = (0.0,) * len(search.candidates[0])
        nonzero = tuple(c for c in search.candidates if any(c))
        dagger = dataclasses.replace(search, candidates=(zero, *nonzero))
        record["round0_fit"] = fit
        # As many epochs as round 0 kept, the last kept: the validation loss is flat within
        # its noise (module docstring; docs/deviations.md §15).
        final = dataclasses.replace(cloning, epochs=fit["best_epoch"] + 1, select="last")
        for r in range(1, rounds + 1):
            previous = cfg.out / f"policy_round{r - 1}"
            seeds_r = range(cfg.timesteps + (r - 1) * refine, cfg.timesteps + r * refine)
            more = collect(cfg.out / f"demonstrations-round{r}", seeds_r, dagger,
                           workers=cfg.n_envs, progress=cfg.progress, policy=previous)  # fmt: skip
            counts_r = outcome_counts(more)
            print(f"jis-train: round {r}, where {previous.name} falls: {counts_r}")
            record[f"demonstrations_round{r}"] = counts_r
            demos = demos + more
            this = cfg.out / f"policy_round{r}"
            if r < rounds and this.with_suffix(".json").is_file():  # resumed: the same fit
                policy = Policy.load(this)
                record[f"round{r}_fit"] = policy.metadata["fit"]
                continue
            policy, fit = fit_policy(demos, final, slices, metadata=record)
            if r < rounds:
                record[f"round{r}_fit"] = fit
                dataclasses.replace(policy, metadata=policy.metadata | {"fit": fit}).save(this)
    record |= {"fit": fit, "wall_time_s_this_call": round(time.perf_counter() - t0, 1)}
    policy = dataclasses.replace(policy, metadata=policy.metadata | record)
    policy.save(cfg.out / "policy_final")
    append_wall(cfg.out, record)
    return record
