"""Static `Config` (fixes shapes and the compiled program) and traced `Hyper` (what a study varies).

`make_train(config)` compiles one program per `Config`; every leaf of `Hyper` is a traced array, so
`jax.vmap(train)(hypers, keys)` runs a whole grid of seeds × onsets × entropies × learning rates at once.
Steps are counted as ML-Agents counted them: a learner's decisions summed over its parallel envs.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Dict, Optional, Tuple

import jax
import jax.numpy as jnp
from flax import struct

from sra.errors import check_known


SWITCH_SAMPLERS = ("sagg", "uniform", "fixed")
"""`Config.switch_samplers`' default (what Hyper.goal_sampler indexed before the field existed)."""


def fmt_steps(x: float) -> str:
    """A step count as people write it: 400K, 2M, 1.5M, 37."""
    x = float(x)
    if x >= 1e6 and x % 1e5 == 0:
        return f"{x / 1e6:g}M"
    if x >= 1e3 and x % 100 == 0:
        return f"{x / 1e3:g}K"
    return f"{x:g}"


@dataclasses.dataclass(frozen=True)
class Config:
    """Static configuration: everything that fixes an array shape or the program's structure."""

    env: str = "sequential_reacher"
    """Registered env name (sra.envs.names())."""
    env_preset: str = "paper"
    """Env preset: 'paper' (the paper's text) or 'unity' (the original code's values)."""
    env_overrides: Tuple[Tuple[str, Any], ...] = ()
    """(field, value) pairs applied on top of the env preset, e.g. (('isi', 42),)."""
    num_envs: int = 20
    """Parallel envs per learner (one shared policy) [paper: 20 agents per Unity environment]."""
    rollout_length: int = 1024
    """Decisions per env per update: buffer = num_envs x rollout_length [ML-Agents buffer 20480]."""
    minibatch_size: int = 512
    """[ML-Agents batch_size]"""
    num_epochs: int = 3
    """Passes over the buffer per update [ML-Agents num_epoch]."""
    total_steps: int = 6_000_000
    """Learner steps to train, rounded up to whole chunks of updates [paper analyses up to 6M]."""
    schedule_steps: int = 20_000_000
    """Learner steps over which lr, epsilon and beta decay linearly (ML-Agents max_steps) [code: 2e7]."""
    hidden_sizes: Tuple[int, ...] = (128, 128)
    """Hidden widths of both the actor and the critic MLP [ML-Agents: 2 x 128]."""
    activation: str = "swish"
    layer_norm: bool = False
    """LayerNorm after each hidden Dense of both the actor and the critic MLP (sra.ppo.MLP), a plasticity-preserving
    learner (Lyle et al. 2023; Juliani & Ash 2024 for PPO). Off: the paper's networks, unchanged."""
    shrink_perturb: bool = False
    """After each update, soft shrink-and-perturb of every parameter by the traced `Hyper.shrink` and
    `Hyper.perturb` (sra.ppo.shrink_perturb; Ash & Adams 2020, Juliani & Ash 2024). Off: no such step in the
    program (and both fields must stay 0); on with both at 0: the same numbers as off, so one program compares
    learners with and without it."""
    normalize_observations: bool = True
    obs_clip: float = 5.0
    """Normalised observations are clipped to +-obs_clip [ML-Agents]."""
    action_clip: float = 3.0
    """Sampled actions are clipped to +-action_clip and divided by it [ML-Agents 0.17]."""
    action_transform: str = "clip"
    """How a Gaussian sample becomes the env's action in [-1, 1]: 'clip' (ML-Agents 0.17: clip to +-action_clip,
    divide by it) or 'tanh' (brax: tanh of the sample). Log-probs are of the raw sample either way (exact for
    PPO's ratio: the squashing's Jacobian cancels)."""
    advantage_norm: str = "buffer"
    """Advantages normalised over the whole update buffer ('buffer', ML-Agents) or per minibatch ('minibatch',
    brax)."""
    entropy_reduce: str = "mean"
    """Entropy bonus of the Gaussian: 'mean' over action dims (ML-Agents) or 'sum' (brax; A times larger)."""
    schedule: str = "linear"
    """lr, epsilon and beta decay linearly over schedule_steps ('linear', ML-Agents) or stay at their initial
    values ('constant', brax)."""
    max_grad_norm: Optional[float] = None
    """Global-norm gradient clipping; None = off (ML-Agents 0.17 did not clip)."""
    updates_per_chunk: int = 10
    """Updates per jitted chunk of the host loop (progress, checkpoints happen between chunks)."""
    goals: str = "none"
    """Goal sampler for goal-conditioned envs (sra.goals): none | sagg | riac | uniform | fixed | reachable, or 'switch': each
    learner uses the sampler of `switch_samplers` that its traced `Hyper.goal_sampler` indexes (by default 0 sagg,
    1 uniform, 2 fixed), so one program compares samplers."""
    switch_samplers: Tuple[str, ...] = SWITCH_SAMPLERS
    """With goals='switch': the samplers one program holds, which `Hyper.goal_sampler` indexes (the first must be a
    region tree: every learner's outcomes also go into it, an observer for learners of the other samplers). Under
    vmap every learner pays for every sampler here, so a study lists only the ones it compares."""
    goal_max_leaves: int = 64
    """Region-tree capacity (SAGG-RIAC / R-IAC): leaves; the tree holds 2 x max_leaves - 1 nodes."""
    goal_g_max: int = 100
    """A region holding more than g_max outcomes is split [spec: 100]."""
    goal_zeta: int = 20
    """Interest window: the zeta most recent outcomes of a region (even, <= g_max) [spec: 20]."""
    goal_candidates: int = 16
    """Candidate split values per goal dimension."""
    maturation: bool = False
    """McSAGG's maturational clock: psi in the training state, grown by competence progress, limits each
    joint's command range (shoulder opens before elbow). Needs a goal sampler."""
    maturation_window: int = 100
    """Competences over which the clock measures competence progress (even)."""
    scheduled_resets: bool = True
    """Envs whose episodes all last `fixed_episode_length` decisions (the reacher, the goal reacher) reset on a
    schedule computed from the (unbatched) update and step counters, so the auto-reset stays a real `lax.cond`
    under the learner vmap instead of a select that runs the reset at every step. False: reset when any env is
    done (the only way for envs of varying episode length). A reset the schedule missed is counted in the
    `reset_misses` metric and stops the run."""
    values_after_rollout: bool = False
    """Compute the critic's values of the rollout's observations (and of the pre-reset next observations that
    bootstrap truncations) in one batched call after the rollout instead of twice per step inside it: the
    same numbers, two fewer critic passes in the sequential loop (the rollout stores the next observations).
    Off by default: measured 0.92x on an H200 at 512 learners (the batched pass moves [T, B, 128] activations
    through memory) and no gain on CPU (BENCHMARKS.md, "fixes")."""
    critic_one_pass: bool = False
    """With the values computed per step (`values_after_rollout` off): the critic's two passes of a decision (its
    observation, and the pre-reset next observation that bootstraps a truncation) as one pass over both stacked, a
    [2 x num_envs] batch instead of two of num_envs. The same math, equal up to float rounding (tested); a speed
    switch (BENCHMARKS.md, "stages")."""
    rollout_unroll: int = 1
    """Decisions per iteration of the rollout's `lax.scan` (its `unroll`): fewer loop iterations with larger
    bodies. The same math at any value, equal up to float rounding (XLA fuses the larger body differently; tested);
    a speed switch (BENCHMARKS.md, "stages")."""
    sgd_unroll: int = 1
    """Minibatch steps per iteration of an epoch's `lax.scan` (its `unroll`), as `rollout_unroll` for the update."""
    matmul_precision: str = "highest"
    """Float32 matmul precision of the training, evaluation and play programs (`jax.default_matmul_precision` while
    they are traced; the networks' and the physics' products alike): 'highest' (float32 on every device, so a GPU
    run computes what the CPU computes up to summation order), 'tensorfloat32' or 'default' (XLA's choice: TF32
    on Ampere and Hopper GPUs, faster products with ~1e-3 relative error each; every GPU run before 2026-12-21 ran
    so). The CPU multiplies in float32 under every setting (tested: the same numbers)."""

    @property
    def buffer_size(self) -> int:
        return self.num_envs * self.rollout_length

    @property
    def num_minibatches(self) -> int:
        return self.buffer_size // self.minibatch_size

    @property
    def num_updates(self) -> int:
        """Updates to run: total_steps rounded up to whole updates, then to whole chunks (a shorter last
        chunk would be a second compiled program)."""
        updates = int(math.ceil(self.total_steps / self.buffer_size))
        return int(math.ceil(updates / self.updates_per_chunk)) * self.updates_per_chunk

    def env_kwargs(self) -> Dict[str, Any]:
        return dict(self.env_overrides)

    def validate(self) -> "Config":
        for name in ("num_envs", "rollout_length", "minibatch_size", "num_epochs", "total_steps",
                     "schedule_steps", "updates_per_chunk", "rollout_unroll", "sgd_unroll"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.buffer_size % self.minibatch_size:
            raise ValueError(
                f"buffer num_envs x rollout_length = {self.num_envs} x {self.rollout_length} = "
                f"{self.buffer_size} is not divisible by minibatch_size {self.minibatch_size}; valid "
                f"minibatch sizes divide {self.buffer_size}")
        if self.minibatch_size > self.buffer_size:
            raise ValueError(f"minibatch_size {self.minibatch_size} exceeds the buffer {self.buffer_size}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"unknown activation {self.activation!r}; valid: {', '.join(ACTIVATIONS)}")
        if not self.hidden_sizes or any(int(h) < 1 for h in self.hidden_sizes):
            raise ValueError(f"hidden_sizes must be positive widths, got {self.hidden_sizes!r}")
        for name, valid in CHOICES.items():
            if getattr(self, name) not in valid:
                raise ValueError(f"unknown {name} {getattr(self, name)!r}; valid: {', '.join(valid)}")
        for name in ("layer_norm", "shrink_perturb", "critic_one_pass"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.critic_one_pass and self.values_after_rollout:
            raise ValueError("critic_one_pass=True needs values_after_rollout=False: with values after the rollout "
                             "the critic already runs as one batched pass, so the switch would do nothing")
        if not self.action_clip > 0:
            raise ValueError(f"action_clip must be > 0, got {self.action_clip!r}")
        from sra.goals import sampler_names  # local import: goals import nothing from here
        valid_goals = ("none",) + sampler_names() + ("switch",)
        if self.goals not in valid_goals:
            raise ValueError(f"unknown goal sampler {self.goals!r}; valid: {', '.join(valid_goals)}")
        for name in ("goal_max_leaves", "goal_g_max", "goal_zeta", "goal_candidates", "maturation_window"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.goals == "switch":
            unknown = [k for k in self.switch_samplers if k not in sampler_names()]
            if unknown or not self.switch_samplers or self.switch_samplers[0] not in ("sagg", "riac"):
                raise ValueError(f"switch_samplers={self.switch_samplers!r} must name known samplers "
                                 f"({', '.join(sampler_names())}), the first a region tree (sagg or riac)")
        if self.maturation and self.goals == "none":
            raise ValueError("maturation needs a goal sampler (goals != 'none'): the clock grows with the "
                             "competence of goal attempts")
        if self.maturation_window < 2 or self.maturation_window % 2:
            raise ValueError(f"maturation_window must be even and >= 2, got {self.maturation_window!r}")
        from sra import envs  # local import: envs import nothing from here
        envs.make_config(self.env, self.env_preset, **self.env_kwargs())  # unknown env, preset or field: an error
        if self.goals != "none" and not envs.is_goal_task(self.env):
            raise ValueError(f"goals={self.goals!r} needs a goal-conditioned env (goal_reacher); env {self.env!r} "
                             "has no goals. Use goals='none' for it.")
        return self

    def to_json(self) -> Dict[str, Any]:
        out = dataclasses.asdict(self)
        out["presets_version"] = PRESETS_VERSION
        return out

    def env_values(self) -> Dict[str, Any]:
        """Every field of the env config this Config resolves to (preset, then overrides): what a run ran with."""
        from sra import envs
        return dataclasses.asdict(envs.make_config(self.env, self.env_preset, **self.env_kwargs()))

    @classmethod
    def from_json(cls, data: Dict[str, Any]) -> "Config":
        """Inverse of `to_json`. A config written before the env presets were renamed (no `presets_version`)
        gets the preset and overrides that give its old values (`LEGACY_PRESETS` of its env)."""
        data = dict(data)
        version = data.pop("presets_version", 1)
        data["env_overrides"] = tuple((k, _tuplify(v)) for k, v in data.get("env_overrides", ()))
        if version < 2:
            from sra import envs
            legacy = envs.legacy_presets(data.get("env", "sequential_reacher"))
            if data.get("env_preset", "paper") in legacy:
                name, extra = legacy[data.get("env_preset", "paper")]
                given = dict(data["env_overrides"])
                data["env_preset"] = name
                data["env_overrides"] = tuple((k, v) for k, v in extra if k not in given) + data["env_overrides"]
        data["hidden_sizes"] = tuple(data.get("hidden_sizes", (128, 128)))
        data["switch_samplers"] = tuple(data.get("switch_samplers", SWITCH_SAMPLERS))
        check_known(data, (f.name for f in dataclasses.fields(cls)), "Config field(s)")
        return cls(**data)


def pinned_precision(config: Config, fn):
    """`fn`, traced under `config.matmul_precision` (wrap a function before jitting it)."""
    @functools.wraps(fn)
    def pinned(*args, **kwargs):
        with jax.default_matmul_precision(config.matmul_precision):
            return fn(*args, **kwargs)
    return pinned


PRESETS_VERSION = 2
"""1: env presets before 2026-12-15 (the reacher's `paper` = ISI 250 physics steps); 2: the frame reading."""


def _tuplify(v):
    return tuple(_tuplify(x) for x in v) if isinstance(v, list) else v


ACTIVATIONS = ("swish", "relu", "tanh", "elu")
CHOICES = {"action_transform": ("clip", "tanh"), "advantage_norm": ("buffer", "minibatch"),
           "entropy_reduce": ("mean", "sum"), "schedule": ("linear", "constant"),
           "matmul_precision": ("highest", "tensorfloat32", "default")}


@struct.dataclass
class Hyper:
    """Traced hyperparameters of one learner. Every leaf may carry a leading sweep axis."""

    learning_rate: jax.Array = 3e-4
    """Initial Adam learning rate, decayed linearly to ~0 over schedule_steps [ML-Agents]."""
    clip_eps: jax.Array = 0.2
    """Initial PPO epsilon, decayed linearly to clip_eps_end [ML-Agents]."""
    clip_eps_end: jax.Array = 0.1
    entropy_coef: jax.Array = 5e-3
    """Initial entropy coefficient β, decayed linearly to entropy_coef_end [ML-Agents default 5e-3]."""
    entropy_coef_end: jax.Array = 1e-5
    gamma: jax.Array = 0.995
    gae_lambda: jax.Array = 0.95
    value_coef: jax.Array = 0.5
    shrink: jax.Array = 0.0
    """Config.shrink_perturb only: the fraction of every parameter removed after each update, in [0, 1]
    (sra.ppo.shrink_perturb; Ash & Adams 2020 ran 1 - 0.4 = 0.6 once per round of new data)."""
    perturb: jax.Array = 0.0
    """Config.shrink_perturb only: the scale, >= 0, of a fresh initialisation of the networks added to their
    kernels after each update (Ash & Adams 2020 ran 0.1 once per round)."""
    curricula: Dict[str, Dict[str, jax.Array]] = struct.field(default_factory=dict)
    """Each registered curriculum's traced parameters under its name, e.g. `{"penalty": {"onset": ..., "penalty":
    ...}, "goals": {"goal_sampler": ..., ...}}`: a curriculum declares its own (`sra.curricula.Curriculum.params`,
    names and defaults) and reads them from here. Every learner carries every registered curriculum's, so the
    learners of a program share one structure; where a curriculum does not apply to a run they change nothing.
    Outside the program they go by their own names, as if flat: `Hyper.create(onset=4e5)`, `h.replace(onset=...)`,
    `h.onset`, a sweep axis `onset`, the learner table's and config.json's columns."""
    env: Dict[str, jax.Array] = struct.field(default_factory=dict)
    """This learner's values of the env's traced fields (e.g. the reacher's `TRACED_PARAMS`: isi, hand_obs, ...),
    encoded as numbers by the env's `encode_params`; empty = the static env config's values. All learners of a
    program carry the same keys (`sra.sweep` fills the rest from the static config)."""

    @classmethod
    def create(cls, **kwargs) -> "Hyper":
        """Every field at its default (the learner's and every registered curriculum's), then `kwargs` by name."""
        kwargs = {HYPER_ALIASES.get(k, k): v for k, v in kwargs.items()}
        check_known(kwargs, scalar_fields() + ("env",), "Hyper field(s)")
        env = {k: jnp.asarray(v, jnp.float32) for k, v in dict(kwargs.pop("env", None) or {}).items()}
        values = {f.name: f.default for f in dataclasses.fields(cls) if f.name not in _NESTED}
        curricula = {owner: dict(params) for owner, params in curriculum_params().items()}
        for k, v in kwargs.items():
            (curricula[PARAM_OWNER[k]] if k in PARAM_OWNER else values)[k] = v
        f32 = lambda d: {k: jnp.asarray(v, jnp.float32) for k, v in d.items()}  # noqa: E731
        return cls(env=env, curricula={o: f32(p) for o, p in curricula.items()}, **f32(values))

    def __getattr__(self, name: str):
        # A curriculum's parameter by its own name (only reached where no field has the name).
        owner = PARAM_OWNER.get(name)
        nested = self.__dict__.get("curricula")
        if owner is not None and nested is not None and owner in nested:
            return nested[owner][name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def flat(self) -> Dict[str, Any]:
        """{name: value} of every scalar field, the curricula's parameters by their own names."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in _NESTED}
        for params in self.curricula.values():
            out.update(params)
        return out

    def to_json(self) -> Dict[str, Any]:
        """Flat, one list per field name (the curricula's parameters too), as config.json has always held it."""
        out = {name: jax.device_get(v).tolist() for name, v in self.flat().items()}
        out["env"] = {k: jax.device_get(v).tolist() for k, v in self.env.items()}
        return out


def _replace(self: Hyper, **updates) -> Hyper:
    """`dataclasses.replace`, where a curriculum's parameter is named as if it were a field."""
    nested = {owner: dict(params) for owner, params in self.curricula.items()}
    plain = {}
    for k, v in updates.items():
        owner = PARAM_OWNER.get(k)
        if owner is not None and owner in nested and "curricula" not in updates:
            nested[owner][k] = v
        else:
            plain[k] = v
    if "curricula" not in plain:
        plain["curricula"] = nested
    return dataclasses.replace(self, **plain)


Hyper.replace = _replace  # flax.struct sets its own `replace` on the class; this one knows the nesting
_NESTED = ("curricula", "env")

CURRICULUM_PARAMS: Dict[str, Dict[str, float]] = {}
"""curriculum name -> {its traced parameter: default} (`register_params`; sra.curricula registers its own)."""
PARAM_OWNER: Dict[str, str] = {}
"""traced parameter name -> the curriculum that owns it."""


def register_params(owner: str, params: Dict[str, float]) -> None:
    """Declare a curriculum's traced parameters (names and defaults; a second call adds to them); every Hyper built
    afterwards carries them under `Hyper.curricula[owner]`. A name may have one owner and must not be a learner
    field."""
    learner = {f.name for f in dataclasses.fields(Hyper)}
    for name in params:
        if name in learner or PARAM_OWNER.get(name, owner) != owner:
            raise ValueError(f"Hyper parameter {name!r} of curriculum {owner!r} is taken by "
                             f"{PARAM_OWNER.get(name, 'the learner')!r}")
    CURRICULUM_PARAMS.setdefault(owner, {}).update({k: float(v) for k, v in params.items()})
    PARAM_OWNER.update({k: owner for k in params})


def curriculum_params() -> Dict[str, Dict[str, float]]:
    """The registered curricula's parameters (importing sra.curricula registers the built-in ones)."""
    import sra.curricula  # noqa: F401  (registers PenaltyOnset's and GoalCurriculum's)
    return CURRICULUM_PARAMS


HYPER_ALIASES = {"entropy": "entropy_coef", "entropy_end": "entropy_coef_end",
                 "mat_rate_shoulder": "mat_rate_proximal", "mat_rate_elbow": "mat_rate_distal"}
"""Names the Hyper fields had before 2026-12-15 (run directories written then still load)."""


def scalar_fields() -> Tuple[str, ...]:
    """Hyper's float values by name: the learner's fields, then every registered curriculum's parameters."""
    learner = tuple(f.name for f in dataclasses.fields(Hyper) if f.name not in _NESTED)
    return learner + tuple(k for params in curriculum_params().values() for k in params)


# Presets: (Config overrides, Hyper overrides).
PRESETS: Dict[str, Tuple[Dict[str, Any], Dict[str, Any]]] = {
    # The paper's learner: ML-Agents 0.17 PPO as the Sequential-Reacher code configured it.
    "mlagents": ({}, {}),
    # ML-Agents' learner with brax PPO's loss conventions (brax.training.agents.ppo defaults): tanh-squashed
    # actions, advantages normalised per minibatch, entropy summed over action dims, constant lr/epsilon/beta.
    # What still differs from brax: a state-independent log-std (brax: softplus of a network output),
    # ML-Agents' small-init mean layer, and the entropy bonus (brax adds the tanh's log-det-Jacobian at a sample;
    # here the raw Gaussian's); the buffer and minibatching stay ML-Agents' (bench/brax_baseline.py).
    "brax": ({"action_transform": "tanh", "advantage_norm": "minibatch", "entropy_reduce": "sum",
              "schedule": "constant"}, {}),
    # Plain `python train.py`: the paper's learner and env, cut to a budget a 2-core CPU trains in minutes.
    # Shorter rollouts (4x the updates per step) learn the task in fewer steps; touches per episode rise
    # from ~2 (random) to ~7 in 3M steps (measured, CPU).
    "cpu": ({"num_envs": 20, "rollout_length": 256, "minibatch_size": 512, "total_steps": 3_000_000,
             "updates_per_chunk": 10}, {}),
    # Many envs per learner, short rollouts: more parallel work per sequential step for GPUs.
    "fast": ({"num_envs": 256, "rollout_length": 80, "minibatch_size": 2048, "num_epochs": 3,
              "updates_per_chunk": 20}, {}),
    # Tests: tiny everything (the goal tree splits after a dozen outcomes).
    "tiny": ({"num_envs": 4, "rollout_length": 32, "minibatch_size": 64, "num_epochs": 2,
              "total_steps": 512, "hidden_sizes": (32, 32), "updates_per_chunk": 2,
              "goal_max_leaves": 8, "goal_g_max": 10, "goal_zeta": 4, "goal_candidates": 4,
              "maturation_window": 8}, {}),
}


def preset(name: str, **config_overrides) -> Tuple[Config, Hyper]:
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; valid presets: {', '.join(PRESETS)}")
    c, h = PRESETS[name]
    check_known(config_overrides, (f.name for f in dataclasses.fields(Config)), "Config field(s)")
    cfg = Config(**{**c, **config_overrides}).validate()
    return cfg, Hyper.create(**h)
