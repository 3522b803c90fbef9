"""PPO as ML-Agents 0.17 ran it, as pure functions: networks, GAE, loss, one update.

Knows nothing about envs. Shapes: T rollout length, B envs of one learner, O observation size, A actions.
ML-Agents details kept: separate actor and critic MLPs (2 x 128, swish), a Gaussian policy with a
state-independent log-std (init 0) and a small-init mean layer, sampled actions clipped to [-3, 3] / 3 for
the env (log-probs of the unclipped sample), value loss clipped with the same epsilon as the policy,
loss = policy + 0.5 value - beta entropy, advantages normalised over the whole update buffer, linear decay
of lr, epsilon and beta over `schedule_steps` learner steps. The 'brax' preset switches four of these to
brax PPO's conventions (Config.action_transform, advantage_norm, entropy_reduce, schedule).

Two plasticity-preserving switches, both off by default (off, the program is the one above, op for op):
`Config.layer_norm` (LayerNorm after each hidden Dense of both networks) and `Config.shrink_perturb` (after each
update, every parameter shrunk by the traced `Hyper.shrink` and perturbed by `Hyper.perturb` times a fresh
initialisation: `shrink_perturb`).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Dict, NamedTuple, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
from brax.training.acme import running_statistics, specs
from flax import struct

from sra.config import Config, Hyper

_ACT: Dict[str, Callable] = {"swish": nn.swish, "relu": nn.relu, "tanh": nn.tanh, "elu": nn.elu}
# log(2 pi e) rounded to float32 as jnp computed it, without touching a device at import (jax.distributed must
# initialise before any computation).
_LOG_2PI_E = float(np.float32(math.log(2 * math.pi * math.e)))


class MLP(nn.Module):
    """Dense layers with `activation` between them. layer_norm: a LayerNorm (flax `nn.LayerNorm`: per sample, over
    the features, learned scale init 1 and bias init 0) between each hidden Dense and its activation, as Lyle et
    al. 2023 ("Understanding plasticity in neural networks") and Juliani & Ash 2024 ("A Study of Plasticity Loss in
    On-Policy Deep RL", NeurIPS) put it into PPO's networks. Off, the module tree is the one before the switch
    existed (Dense_0, Dense_1, ...), so old checkpoints load."""

    hidden_sizes: Sequence[int]
    out_size: int
    activation: str = "swish"
    out_scale: float = 1.0
    layer_norm: bool = False

    @nn.compact
    def __call__(self, x):
        act = _ACT[self.activation]
        for h in self.hidden_sizes:
            x = nn.Dense(h, kernel_init=nn.initializers.variance_scaling(1.0, "fan_in", "truncated_normal"))(x)
            if self.layer_norm:
                x = nn.LayerNorm()(x)
            x = act(x)
        return nn.Dense(self.out_size,
                        kernel_init=nn.initializers.variance_scaling(self.out_scale, "fan_in", "truncated_normal"))(x)


class Actor(nn.Module):
    """Gaussian policy: mean from an MLP, log-std a free parameter (state-independent)."""

    hidden_sizes: Sequence[int]
    action_size: int
    activation: str = "swish"
    layer_norm: bool = False

    @nn.compact
    def __call__(self, obs):
        # ML-Agents initialises the mean layer with kernel scale 0.01: near-zero actions at the start.
        mean = MLP(self.hidden_sizes, self.action_size, self.activation, out_scale=0.01,
                   layer_norm=self.layer_norm)(obs)
        log_std = self.param("log_std", nn.initializers.zeros, (self.action_size,))
        return mean, jnp.broadcast_to(log_std, mean.shape)


class Critic(nn.Module):
    hidden_sizes: Sequence[int]
    activation: str = "swish"
    layer_norm: bool = False

    @nn.compact
    def __call__(self, obs):
        return MLP(self.hidden_sizes, 1, self.activation, layer_norm=self.layer_norm)(obs)[..., 0]


@struct.dataclass
class Params:
    actor: Any
    critic: Any


@struct.dataclass
class Learner:
    """Everything PPO updates: parameters, optimiser state, observation normaliser."""

    params: Params
    opt_state: Any
    normalizer: running_statistics.RunningStatisticsState


class Networks(NamedTuple):
    actor: Actor
    critic: Critic
    optimizer: optax.GradientTransformation
    config: Config


def make_networks(config: Config, action_size: int) -> Networks:
    actor = Actor(tuple(config.hidden_sizes), action_size, config.activation, config.layer_norm)
    critic = Critic(tuple(config.hidden_sizes), config.activation, config.layer_norm)
    # Adam's direction only: the step size comes from the lr schedule of a traced hyperparameter.
    adam = optax.scale_by_adam(eps=1e-8)
    optimizer = adam if config.max_grad_norm is None else optax.chain(
        optax.clip_by_global_norm(config.max_grad_norm), adam)
    return Networks(actor, critic, optimizer, config)


def init_params(nets: Networks, key: jax.Array, obs_size: int) -> Params:
    """A fresh draw of both networks' parameters from their initialisers."""
    ka, kc = jax.random.split(key)
    dummy = jnp.zeros((1, obs_size), jnp.float32)
    return Params(nets.actor.init(ka, dummy), nets.critic.init(kc, dummy))


def init_learner(nets: Networks, key: jax.Array, obs_size: int) -> Learner:
    params = init_params(nets, key, obs_size)
    normalizer = running_statistics.init_state(specs.Array((obs_size,), jnp.float32))
    return Learner(params, nets.optimizer.init(params), normalizer)


def normalize(nets: Networks, learner: Learner, obs: jax.Array) -> jax.Array:
    if not nets.config.normalize_observations:
        return obs
    return running_statistics.normalize(obs, learner.normalizer, max_abs_value=nets.config.obs_clip)


def policy(nets: Networks, params: Params, norm_obs: jax.Array):
    """(mean, log_std) of the Gaussian, each [..., A]."""
    return nets.actor.apply(params.actor, norm_obs)


def value(nets: Networks, params: Params, norm_obs: jax.Array) -> jax.Array:
    return nets.critic.apply(params.critic, norm_obs)


def gaussian_log_prob(x, mean, log_std):
    """Sum over the action dims: [..., A] -> [...]."""
    z = (x - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z * z - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def gaussian_entropy(log_std, reduce: str = "mean"):
    """Entropy per action dim, averaged (ML-Agents reports and weights it so) or summed (brax): [..., A] -> [...]."""
    per_dim = 0.5 * _LOG_2PI_E + log_std
    return jnp.sum(per_dim, axis=-1) if reduce == "sum" else jnp.mean(per_dim, axis=-1)


def to_env_action(config: Config, raw):
    """The env's action in [-1, 1] from a Gaussian sample (Config.action_transform)."""
    if config.action_transform == "tanh":
        return jnp.tanh(raw)
    return jnp.clip(raw, -config.action_clip, config.action_clip) / config.action_clip


def sample_action(nets: Networks, params: Params, norm_obs, key):
    """Returns (raw sample [.., A] for the log-prob, env action clipped to [-1, 1], log-prob [..])."""
    mean, log_std = policy(nets, params, norm_obs)
    raw = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    return raw, to_env_action(nets.config, raw), gaussian_log_prob(raw, mean, log_std)


def deterministic_action(nets: Networks, params: Params, norm_obs):
    mean, _ = policy(nets, params, norm_obs)
    return to_env_action(nets.config, mean)


def compute_gae(rewards, values, next_values, dones, terminations, gamma, lam):
    """Generalised advantage estimation as a reverse scan.

    Args:
      rewards, values, dones, terminations: [T, B]. `dones` ends the recursion (episode boundary);
        `terminations` (a subset of dones) also stops bootstrapping.
      next_values: [T, B], V(s_{t+1}): on truncated steps the value of the episode's final observation
        (before the auto-reset), so a time limit bootstraps instead of looking like a terminal state.
      gamma, lam: scalars (traced).
    Returns:
      advantages [T, B], returns (advantages + values) [T, B].
    """
    deltas = rewards + gamma * (1.0 - terminations) * next_values - values

    def body(acc, xs):
        delta, done = xs
        acc = delta + gamma * lam * (1.0 - done) * acc
        return acc, acc

    _, adv = jax.lax.scan(body, jnp.zeros_like(deltas[0]), (deltas, dones), reverse=True)
    return adv, adv + values


class Batch(NamedTuple):
    """One update's data, flattened to [N] samples (N = T x B)."""

    obs: jax.Array         # [N, O] raw observations
    raw_actions: jax.Array  # [N, A]
    log_probs: jax.Array   # [N]
    values: jax.Array      # [N]
    advantages: jax.Array  # [N]
    returns: jax.Array     # [N]


def schedules(config: Config, hyper: Hyper, learner_steps) -> Dict[str, jax.Array]:
    """ML-Agents' linear decays of lr (to 1e-10), epsilon and beta over schedule_steps learner steps, or the
    initial values throughout (Config.schedule == 'constant')."""
    if config.schedule == "constant":
        zero = jnp.zeros_like(jnp.asarray(learner_steps, jnp.float32))
        return {"learning_rate": hyper.learning_rate + zero, "clip_eps": hyper.clip_eps + zero,
                "entropy_coef_now": hyper.entropy_coef + zero}
    n = config.schedule_steps
    return {
        "learning_rate": optax.linear_schedule(hyper.learning_rate, 1e-10, n)(learner_steps),
        "clip_eps": optax.linear_schedule(hyper.clip_eps, hyper.clip_eps_end, n)(learner_steps),
        "entropy_coef_now": optax.linear_schedule(hyper.entropy_coef, hyper.entropy_coef_end, n)(learner_steps),
    }


def loss_fn(params: Params, nets: Networks, learner: Learner, mb: Batch, clip_eps, entropy_coef, value_coef):
    if nets.config.advantage_norm == "minibatch":
        mb = mb._replace(advantages=(mb.advantages - mb.advantages.mean()) / (mb.advantages.std() + 1e-8))
    norm_obs = normalize(nets, learner, mb.obs)
    mean, log_std = policy(nets, params, norm_obs)
    log_probs = gaussian_log_prob(mb.raw_actions, mean, log_std)
    ratio = jnp.exp(log_probs - mb.log_probs)
    clipped = jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps)
    policy_loss = -jnp.mean(jnp.minimum(ratio * mb.advantages, clipped * mb.advantages))

    v = value(nets, params, norm_obs)
    v_clipped = mb.values + jnp.clip(v - mb.values, -clip_eps, clip_eps)
    value_loss = jnp.mean(jnp.maximum((mb.returns - v) ** 2, (mb.returns - v_clipped) ** 2))

    entropy = jnp.mean(gaussian_entropy(log_std, nets.config.entropy_reduce))
    total = policy_loss + value_coef * value_loss - entropy_coef * entropy
    log_ratio = log_probs - mb.log_probs
    stats = {
        "policy_loss": policy_loss,
        "value_loss": value_loss,
        "policy_entropy": entropy,
        "approx_kl": jnp.mean((ratio - 1.0) - log_ratio),
        "clip_fraction": jnp.mean((jnp.abs(ratio - 1.0) > clip_eps).astype(jnp.float32)),
    }
    return total, stats


def update(nets: Networks, learner: Learner, batch: Batch, hyper: Hyper, learner_steps, key):
    """num_epochs passes of shuffled minibatches over `batch` ([N] samples). Returns (learner, stats)."""
    cfg = nets.config
    sched = schedules(cfg, hyper, learner_steps)
    if cfg.advantage_norm == "buffer":
        adv = batch.advantages
        batch = batch._replace(advantages=(adv - adv.mean()) / (adv.std() + 1e-8))
    lr = sched["learning_rate"]
    grad_fn = jax.grad(loss_fn, has_aux=True)
    n_mb = cfg.num_minibatches

    def minibatch_step(learner: Learner, mb: Batch):
        grads, stats = grad_fn(learner.params, nets, learner, mb, sched["clip_eps"], sched["entropy_coef_now"],
                               hyper.value_coef)
        direction, opt_state = nets.optimizer.update(grads, learner.opt_state, learner.params)
        params = optax.apply_updates(learner.params, jax.tree.map(lambda d: -lr * d, direction))
        return learner.replace(params=params, opt_state=opt_state), stats

    def epoch(learner: Learner, k):
        perm = jax.random.permutation(k, cfg.buffer_size)
        shuffled = jax.tree.map(
            lambda x: jnp.take(x, perm, axis=0).reshape((n_mb, cfg.minibatch_size) + x.shape[1:]), batch)
        return jax.lax.scan(minibatch_step, learner, shuffled, unroll=cfg.sgd_unroll)

    learner, stats = jax.lax.scan(epoch, learner, jax.random.split(key, cfg.num_epochs))
    if cfg.shrink_perturb:  # a key of its own (fold_in), so the epochs' keys are the switch-off program's
        fresh = init_params(nets, jax.random.fold_in(key, SHRINK_PERTURB_STREAM), batch.obs.shape[-1])
        learner = learner.replace(params=shrink_perturb(learner.params, fresh, hyper.shrink, hyper.perturb))
    stats = jax.tree.map(jnp.mean, stats)
    stats.update(sched)
    return learner, stats


SHRINK_PERTURB_STREAM = 0x5350
"""fold_in constant of the update key that draws shrink-and-perturb's fresh initialisation."""
RANDOM_INIT_LEAVES = ("kernel",)
"""Parameter names whose initialiser is random (the Dense kernels); every other leaf (biases, LayerNorm scale and
bias, the policy's log-std) starts at a constant."""


def shrink_perturb(params, fresh, shrink, perturb):
    """Soft shrink-and-perturb (Ash & Adams 2020, "On Warm-Starting Neural Network Training", NeurIPS; applied at
    every update, the "soft" variant of Juliani & Ash 2024, which with LayerNorm they found mitigates plasticity loss
    in PPO; Dohare et al. 2024, Nature, for the loss itself): with `fresh` a new draw from the networks' initialisers,

        kernel  <- (1 - shrink) * kernel + perturb * fresh_kernel     (shrink toward 0, noise of the layer's init)
        other   <- (1 - shrink) * other  + shrink  * init_value       (biases, LayerNorm scale/bias, log-std)

    The leaves that start at a constant (`RANDOM_INIT_LEAVES` names the others) are pulled toward that constant with
    the shrink's own weight, so shrink and perturb leave them at their init in the steady state; Ash & Adams' code
    (github.com/JordanAsh/warm_start, run.py: `shrink * p + perturb * new_init` for every parameter, `--shrink 0.4
    --perturb 0.1` once per round of new data) would drive a LayerNorm scale (init 1) to perturb / shrink instead.
    For the zero-init leaves both formulas agree. Exact at shrink = perturb = 0 (p * 1 + 0 * f = p for finite f),
    so learners without it can share a program with learners with it. The soft variant's per-step values are in
    Juliani & Ash's appendix table (not checked here): `Hyper.shrink`, `Hyper.perturb` are fields for that reason.

    Args: params, fresh: Params of the same structure; shrink in [0, 1], perturb >= 0: scalars (traced).
    """
    one = jnp.ones((), jnp.float32)

    def leaf(path, p, f):
        name = getattr(path[-1], "key", getattr(path[-1], "name", ""))
        noise = perturb if name in RANDOM_INIT_LEAVES else shrink
        return p * (one - shrink) + noise * f

    return jax.tree_util.tree_map_with_path(leaf, params, fresh)


def check_hyper(config: Config, hyper: Hyper) -> None:
    """Host-side check of the learner's traced fields (any leading learner axis): a ValueError naming the value."""
    shrink = np.asarray(jax.device_get(hyper.shrink), np.float64)
    perturb = np.asarray(jax.device_get(hyper.perturb), np.float64)
    bad = shrink[~((shrink >= 0) & (shrink <= 1))]
    if bad.size:
        raise ValueError(f"Hyper.shrink={float(bad.ravel()[0]):.6g} must be in [0, 1] (the fraction of each weight "
                         "shrink-and-perturb removes per update)")
    bad = perturb[~((perturb >= 0) & np.isfinite(perturb))]
    if bad.size:
        raise ValueError(f"Hyper.perturb={float(bad.ravel()[0]):.6g} must be a finite number >= 0 (the scale of the "
                         "fresh initialisation added per update)")
    if not config.shrink_perturb and (np.any(shrink != 0) or np.any(perturb != 0)):
        raise ValueError(f"Hyper.shrink={[float(f'{x:.6g}') for x in np.unique(shrink)]}, perturb="
                         f"{[float(f'{x:.6g}') for x in np.unique(perturb)]} need "
                         "Config.shrink_perturb=True (a static switch: without it the update has no shrink-and-"
                         "perturb step); set it, or leave shrink and perturb at 0")
