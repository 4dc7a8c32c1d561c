"""A trained policy as plain arrays: exported from SB3, loaded without pickle, run in numpy.

An SB3 ``.zip`` holds cloudpickled objects (spaces, schedules) and a ``VecNormalize``
``.pkl`` is a pickle: loading either runs whatever code the file names, so neither is fit
to ship or to load from someone else. :func:`export_policy` keeps what acting needs, the
deterministic actor's layers and the observation statistics, in two files:

* ``<name>.npz``: the arrays (``np.load(..., allow_pickle=False)`` refuses object arrays);
* ``<name>.json``: the format tag, the layers' activations, the output squashing, the
  normalisation constants, the env id and keyword arguments it was trained on, and how it
  was trained.

:class:`Policy` loads them with :mod:`json` and :func:`numpy.load` only, so no code from
the files is ever run, and acts with a few matrix products (no torch needed).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FORMAT", "Policy", "export_policy", "policy_digest", "shipped_policy_path"]

#: Format tag written to and checked in the JSON file.
FORMAT = "jis-gym-policy/1"
_ACTIVATIONS = {
    "tanh": np.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
    "elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
    "identity": lambda x: x,
}
#: The policy shipped in the package (``jis_gym/policies``), by name.
SHIPPED_POLICY = "hrp4_push_recovery"


def shipped_policy_path(name: str = SHIPPED_POLICY) -> Path:
    """Path prefix (without suffix) of a policy shipped in ``jis_gym.policies``."""
    folder = resources.files("jis_gym.policies")
    path = Path(str(folder.joinpath(f"{name}.json")))
    if not path.is_file():
        shipped = sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))
        raise FileNotFoundError(f"no shipped policy {name!r}; shipped: {shipped}")
    return path.with_suffix("")


def checked_action_deadzone(value: Any, owner: str) -> float | None:
    """``value`` as a dead zone (:attr:`Policy.action_deadzone`): None, or a number in
    [0, 1) as a float; a ValueError naming ``owner`` otherwise."""
    if value is None:
        return None
    if not (isinstance(value, (int, float)) and not isinstance(value, bool) and 0.0 <= value < 1.0):
        raise ValueError(f"{owner} action_deadzone must be in [0, 1) or None, got {value!r}")
    return float(value)


#: How :attr:`Policy.action_deadzone` is read: per component, or over the whole action.
DEADZONE_MODES = ("component", "action")


def checked_deadzone_mode(value: Any, owner: str) -> str:
    """``value`` as a :data:`DEADZONE_MODES` entry; a ValueError naming ``owner`` otherwise."""
    if value not in DEADZONE_MODES:
        raise ValueError(f"{owner} deadzone_mode must be one of {list(DEADZONE_MODES)}, "
                         f"got {value!r}")  # fmt: skip
    return str(value)


def policy_digest(path: str | Path | None = None) -> str:
    """SHA-256 (16 hex digits) of a policy's two files (by default the shipped policy's):
    what it computes, so that a run of ``jis-policy`` is keyed by the policy itself, not by
    the path it was loaded from."""
    import hashlib

    prefix = shipped_policy_path() if path is None else Path(path)
    if prefix.suffix in (".json", ".npz"):
        prefix = prefix.with_suffix("")
    digest = hashlib.sha256()
    for suffix in (".json", ".npz"):
        file = prefix.with_suffix(suffix)
        if not file.is_file():
            raise FileNotFoundError(f"policy file {file} does not exist")
        digest.update(file.read_bytes())
    return digest.hexdigest()[:16]


@dataclass(frozen=True)
class Policy:
    """A deterministic MLP policy with observation normalisation, or an ensemble of such
    MLPs of one shape on one normalisation, which acts with the mean of their actions.

    Attributes:
        weights, biases: per layer, ``(out, in)`` and ``(out,)``; for an ensemble of ``M``
            members, ``(M, out, in)`` and ``(M, out)``.
        activations: per hidden layer, a name of :data:`_ACTIVATIONS` (the last layer has
            none; its output goes through ``squash``).
        squash: ``"clip"`` (PPO: clip to [-1, 1]) or ``"tanh"`` (SAC).
        mean_clip: the last layer's output is clipped to ``[-mean_clip, mean_clip]`` before
            ``squash`` (SB3's SAC actor with gSDE, ``clip_mean``); ``None``: not clipped.
        action_levels: the values an action component can take, ascending: each component
            of the (mean) action is replaced by the nearest of them (a policy cloned from
            demonstrations whose actions take only these values acts with the nearest
            demonstrated one, not with a blend of them); ``None``: not rounded.
        action_deadzone: each component of the (mean) action smaller than this in
            magnitude is zero, the others are kept (a cloned policy's hedge between a zero
            label and a non-zero one, a small action no demonstration took, is not
            applied; where the fit commits, its action is); in [0, 1), applied before
            ``action_levels``; ``None``: none.
        deadzone_mode: ``"component"``: each component below ``action_deadzone`` is zero
            on its own; ``"action"``: the whole action is zero when every component is
            below it (its max-norm, the nearest label of every axis being zero) and kept
            whole otherwise, so that a committed action keeps the smaller components it
            is blended with.
        obs_mean, obs_var: normalisation statistics (``None``: no normalisation).
        clip_obs, epsilon: as SB3's ``VecNormalize``.
        metadata: the JSON file's contents (env id and kwargs, training record).
    """

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    activations: tuple[str, ...]
    squash: str = "clip"
    mean_clip: float | None = None
    action_levels: tuple[float, ...] | None = None
    action_deadzone: float | None = None
    deadzone_mode: str = "component"
    obs_mean: np.ndarray | None = None
    obs_var: np.ndarray | None = None
    clip_obs: float = 10.0
    epsilon: float = 1e-8
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.weights) != len(self.biases) or len(self.activations) != len(self.weights) - 1:
            raise ValueError("policy: need one bias per weight and one activation per hidden layer")
        ndim = self.weights[0].ndim
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if w.ndim != ndim or ndim not in (2, 3) or b.shape != w.shape[:-1]:
                raise ValueError(f"policy: layer {k}: weights {w.shape} and biases {b.shape} are "
                                 "not (out, in) and (out,), or (members, out, in) and "
                                 "(members, out) with as many members in every layer")  # fmt: skip
        for name in self.activations:
            if name not in _ACTIVATIONS:
                valid = list(_ACTIVATIONS)
                raise ValueError(f"policy: unknown activation {name!r}; valid: {valid}")
        if self.squash not in ("clip", "tanh"):
            raise ValueError(f"policy: squash must be 'clip' or 'tanh', got {self.squash!r}")
        if self.mean_clip is not None and not (
            isinstance(self.mean_clip, (int, float)) and 0.0 < self.mean_clip < math.inf
        ):
            raise ValueError(f"policy: mean_clip must be > 0 and finite or None, "
                             f"got {self.mean_clip!r}")  # fmt: skip
        if self.action_levels is not None:
            levels = tuple(self.action_levels)
            numbers = all(isinstance(v, (int, float)) and -1.0 <= v <= 1.0 for v in levels)
            if not (levels and numbers and all(np.diff(levels) > 0)):
                raise ValueError("policy: action_levels must be strictly ascending "
                                 f"values in [-1, 1] or None, got {self.action_levels!r}")
            object.__setattr__(self, "action_levels", tuple(float(v) for v in levels))
        object.__setattr__(self, "action_deadzone",
                           checked_action_deadzone(self.action_deadzone, "policy:"))  # fmt: skip
        object.__setattr__(self, "deadzone_mode",
                           checked_deadzone_mode(self.deadzone_mode, "policy:"))  # fmt: skip
        for k in range(1, len(self.weights)):
            takes, gives = self.weights[k].shape[-1], self.weights[k - 1].shape[-2]
            if takes != gives:
                raise ValueError(f"policy: layer {k} takes {takes} inputs, "
                                 f"layer {k - 1} gives {gives}")  # fmt: skip

    @property
    def members(self) -> int:
        """Networks averaged: 1 for a single MLP."""
        return 1 if self.weights[0].ndim == 2 else int(self.weights[0].shape[0])

    @property
    def observation_size(self) -> int:
        return int(self.weights[0].shape[-1])

    @property
    def action_size(self) -> int:
        return int(self.weights[-1].shape[-2])

    @property
    def env_id(self) -> str:
        return str(self.metadata.get("env_id", "jis_gym/HRP4PushRecovery-v1"))

    @property
    def env_kwargs(self) -> dict[str, Any]:
        return dict(self.metadata.get("env_kwargs", {}))

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """The action for one observation ``(N,)`` (or a batch ``(B, N)``)."""
        x = np.asarray(observation, dtype=np.float64)
        if x.shape[-1] != self.observation_size:
            raise ValueError(f"policy expects observations of size {self.observation_size}, "
                             f"got shape {x.shape}")  # fmt: skip
        if self.obs_mean is not None:
            x = np.clip((x - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon),
                        -self.clip_obs, self.clip_obs)  # fmt: skip
        if self.members > 1:  # (members, ..., features) through the stacked layers
            x = np.broadcast_to(x, (self.members, *x.shape))
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if w.ndim == 2:
                x = x @ w.T + b
            else:  # member m's rows through member m's layer
                x = np.einsum("m...i,moi->m...o", x, w) + b.reshape(
                    b.shape[0], *(1,) * (x.ndim - 2), b.shape[1])
            if k < len(self.activations):
                x = _ACTIVATIONS[self.activations[k]](x)
        if self.mean_clip is not None:
            x = np.clip(x, -self.mean_clip, self.mean_clip)
        action = np.tanh(x) if self.squash == "tanh" else np.clip(x, -1.0, 1.0)
        action = action if self.members == 1 else action.mean(axis=0)
        if self.action_deadzone is not None:
            small = np.abs(action) < self.action_deadzone
            if self.deadzone_mode == "action":
                small = small.all(axis=-1, keepdims=True)
            action = np.where(small, 0.0, action)
        if self.action_levels is None:
            return action
        levels = np.asarray(self.action_levels)
        return levels[np.argmin(np.abs(action[..., None] - levels), axis=-1)]

    # ------------------------------------------------------------------ files
    @classmethod
    def load(cls, path: str | Path | None = None) -> Policy:
        """Load ``<path>.json`` and ``<path>.npz`` (a suffix on ``path`` is ignored); by
        default the shipped policy. Only JSON and non-object arrays are read."""
        prefix = shipped_policy_path() if path is None else Path(path)
        if prefix.suffix in (".json", ".npz"):
            prefix = prefix.with_suffix("")
        meta_path, array_path = prefix.with_suffix(".json"), prefix.with_suffix(".npz")
        for p in (meta_path, array_path):
            if not p.is_file():
                raise FileNotFoundError(f"policy file {p} does not exist")
        meta = json.loads(meta_path.read_text())
        if meta.get("format") != FORMAT:
            raise ValueError(f"{meta_path}: format {meta.get('format')!r} is not {FORMAT!r}")
        with np.load(array_path, allow_pickle=False) as arrays:
            n = int(meta["layers"])
            weights = tuple(np.array(arrays[f"weight_{k}"], dtype=np.float64) for k in range(n))
            biases = tuple(np.array(arrays[f"bias_{k}"], dtype=np.float64) for k in range(n))
            mean = np.array(arrays["obs_mean"]) if "obs_mean" in arrays else None
            var = np.array(arrays["obs_var"]) if "obs_var" in arrays else None
        norm = meta.get("normalization") or {}
        return cls(
            weights=weights, biases=biases, activations=tuple(meta["activations"]),
            squash=meta["squash"], mean_clip=meta.get("mean_clip"),
            action_levels=meta.get("action_levels"),
            action_deadzone=meta.get("action_deadzone"),
            deadzone_mode=meta.get("deadzone_mode", "component"), obs_mean=mean, obs_var=var,
            clip_obs=float(norm.get("clip_obs", 10.0)), epsilon=float(norm.get("epsilon", 1e-8)),
            metadata=meta,
        )  # fmt: skip

    def save(self, path: str | Path) -> Path:
        """Write ``<path>.json`` and ``<path>.npz``; returns the prefix."""
        prefix = Path(path)
        if prefix.suffix in (".json", ".npz"):
            prefix = prefix.with_suffix("")
        prefix.parent.mkdir(parents=True, exist_ok=True)
        arrays = {f"weight_{k}": w for k, w in enumerate(self.weights)}
        arrays |= {f"bias_{k}": b for k, b in enumerate(self.biases)}
        if self.obs_mean is not None:
            arrays |= {"obs_mean": self.obs_mean, "obs_var": self.obs_var}
        np.savez(prefix.with_suffix(".npz"), **arrays)
        meta = {
            **self.metadata, "format": FORMAT, "layers": len(self.weights),
            "activations": list(self.activations), "squash": self.squash,
            "mean_clip": self.mean_clip, "action_levels": self.action_levels,
            "action_deadzone": self.action_deadzone, "deadzone_mode": self.deadzone_mode,
            **({"members": self.members} if self.members > 1 else {}),
            "normalization": None if self.obs_mean is None
            else {"clip_obs": self.clip_obs, "epsilon": self.epsilon},
        }  # fmt: skip
        prefix.with_suffix(".json").write_text(json.dumps(meta, indent=1, default=_json_default))
        return prefix


def _json_default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, tuple):
        return list(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def _linear_stack(modules) -> tuple[list[np.ndarray], list[np.ndarray], list[str]]:
    """Weights, biases and activations of a torch ``Sequential`` of Linear + activation."""
    import torch.nn as nn

    names = {nn.Tanh: "tanh", nn.ReLU: "relu", nn.ELU: "elu"}
    weights, biases, acts = [], [], []
    for m in modules:
        if isinstance(m, nn.Linear):
            weights.append(m.weight.detach().cpu().numpy().astype(np.float64))
            biases.append(m.bias.detach().cpu().numpy().astype(np.float64))
        elif type(m) in names:
            acts.append(names[type(m)])
        elif not isinstance(m, (nn.Identity, nn.Flatten)):
            raise ValueError(f"cannot export a {type(m).__name__} layer")
    return weights, biases, acts


def export_policy(model, vec_normalize=None, *, metadata: dict[str, Any] | None = None) -> Policy:
    """The deterministic actor of an SB3 PPO or SAC ``MlpPolicy``, with the observation
    statistics of ``vec_normalize`` (an SB3 ``VecNormalize``, or None)."""
    from stable_baselines3 import PPO, SAC

    policy = model.policy
    mean_clip = None
    if isinstance(model, PPO):
        w, b, acts = _linear_stack(policy.mlp_extractor.policy_net)
        w2, b2, _ = _linear_stack([policy.action_net])
        squash, algo = "clip", "ppo"
        if getattr(policy, "squash_output", False):
            raise ValueError("PPO with squash_output=True (gSDE) is not supported")
    elif isinstance(model, SAC):
        import torch.nn as nn

        w, b, acts = _linear_stack(policy.actor.latent_pi)
        mu = policy.actor.mu  # with gSDE: Sequential(Linear, Hardtanh(-clip_mean, clip_mean))
        head = list(mu) if isinstance(mu, nn.Sequential) else [mu]
        if head and isinstance(head[-1], nn.Hardtanh):
            if head[-1].min_val != -head[-1].max_val:
                raise ValueError("export_policy: an asymmetric Hardtanh on the mean")
            mean_clip = float(head[-1].max_val)
            head = head[:-1]
        w2, b2, _ = _linear_stack(head)
        squash, algo = "tanh", "sac"
    else:
        raise ValueError(f"export_policy: PPO or SAC, got {type(model).__name__}")
    if len(acts) != len(w):
        raise ValueError("export_policy: every hidden layer needs an activation")
    mean = var = None
    clip_obs, eps = 10.0, 1e-8
    if vec_normalize is not None and vec_normalize.norm_obs:
        mean = np.asarray(vec_normalize.obs_rms.mean, dtype=np.float64)
        var = np.asarray(vec_normalize.obs_rms.var, dtype=np.float64)
        clip_obs, eps = float(vec_normalize.clip_obs), float(vec_normalize.epsilon)
    return Policy(
        weights=tuple(w + w2), biases=tuple(b + b2), activations=tuple(acts), squash=squash,
        mean_clip=mean_clip, obs_mean=mean, obs_var=var, clip_obs=clip_obs, epsilon=eps,
        metadata={"algo": algo, **(metadata or {})},
    )  # fmt: skip
