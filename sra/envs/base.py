"""The env contract: what the training loop, the wrappers and the studies may rely on, and nothing more.

Every sra env is a brax `Env` (`reset(rng) -> State`, `step(state, action) -> State`, `observation_size`,
`action_size`), so brax's and MuJoCo Playground's tools drive it too. On top of that an env *declares*:

- `episode_stats`: the per-episode statistics `EpisodeStats` accumulates (`EpisodeStat`: a per-decision signal of
  `State.metrics` summed over the episode, optionally divided by another sum) and the training loop reports per
  update. `return` and `length` are always there. Nothing outside the env lists an env's metric names.
- `loop_inputs()`: the values the training loop (its curricula) may write before every step, with the defaults
  `reset` puts there: they live in `info["loop"]`, one sub-dict that `AutoReset` keeps whole over a reset. E.g. the
  reacher's `penalty_coef` (the movement-penalty curriculum) and `params` (its traced fields); a goal task's
  `goal_pending` (the goal sampler); `joint_range` (the maturational clock, added by `ActionRange`).
- `traced_params`: fields of its config that may vary per learner inside one program (`Hyper.env`), read from
  `info["loop"]["params"]`; `with_params(state, params)` installs a learner's values.
- `fixed_episode_length`: set when every episode lasts exactly that many decisions (the loop may then reset on a
  schedule).
- optional hooks `after_reset(state)` (a goal task starts the episode at its pending goal) and
  `carry_over(prev, fresh)` (what of a finished episode runs on into the next, e.g. the reacher's ISI).

What the loop and the wrappers read of every state (`reset` puts it there, `step` keeps it): `info["rng"]` (the
auto-reset draws the next episode's key from it), `info["truncation"]` (1 where the decision hit the time limit),
`info["loop"]` with the declared loop inputs, and `metrics` with the declared `step_metrics`, `nonfinite` and the
signals the `episode_stats` sum; reset and step states share one structure. An env may write only its task
(`reset_task`, `step_task`) and leave all of this to `MjxTask.reset` / `MjxTask.step`, as the built-in envs do;
tests/test_env_contract.py checks every registered env against this.

`MjxTask` (after Playground's `MjxEnv`) holds what every MJX task shares: the model and its MJX copy, `dt`, the
non-finite check and the episode clock. `GoalTask` adds the goal-space contract SAGG-RIAC and the evaluation
need: `goal_dim`, `goal_lower` / `goal_upper`, `uniform_goal`, `fixed_targets`, `reachable`, `achieved`,
`with_goal`, the competence kind and `goals_per_episode`; its step reports the per-attempt metrics
`ATTEMPT_METRICS` (goal, competence, attempt_done, reachable) that the goal curriculum feeds to the sampler.
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Dict, Optional, Tuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

from sra.errors import check_known

ACTIVE_RGBA = (0.1, 0.85, 0.2, 1.0)
"""Rendering: the active target's (and a goal's) colour, opaque green."""
INACTIVE_RGBA = (0.5, 0.5, 0.5, 0.25)
"""Rendering: the other targets' colour, translucent grey."""
GOAL_RGBA = (0.1, 0.85, 0.2, 0.6)

LOOP = "loop"
"""The info sub-dict the training loop writes and `AutoReset` keeps."""

ATTEMPT_METRICS = ("goal", "competence", "attempt_done", "reachable")
"""Per-decision metrics of a goal task that describe the attempt the decision finished (if `attempt_done`)."""


@dataclasses.dataclass(frozen=True)
class EpisodeStat:
    """A per-episode statistic: the episode's sum of the per-decision signal `total` (a key of `State.metrics`,
    or 'reward'), divided by the episode's sum of `per` ('length' = decisions) when given.

    Per update the loop reports the mean over the episodes that finished in it, or with `pooled` the ratio of the
    sums over those episodes (e.g. response time: all touches' response times / all touches). `label` names it for
    people; `headline` stats are the ones a run's end-of-training summary prints (first vs last tenth)."""

    name: str
    total: str
    per: Optional[str] = None
    pooled: bool = False
    label: str = ""
    headline: bool = False


RETURN = EpisodeStat("return", "reward", label="return per episode", headline=True)
LENGTH = EpisodeStat("length", "length", label="decisions per episode")


JACOBIANS = {"auto": mujoco.mjtJacobian.mjJAC_AUTO, "dense": mujoco.mjtJacobian.mjJAC_DENSE,
             "sparse": mujoco.mjtJacobian.mjJAC_SPARSE}
"""An env config's `jacobian` -> MuJoCo's option, which picks MJX's mass-matrix factorisation and solves
(`mujoco.mjx.support.is_sparse`): dense = `jax.scipy.linalg.cho_factor` / `cho_solve`, sparse = MJX's LDL."""


def check_jacobian(value) -> None:
    if value not in JACOBIANS:
        raise ValueError(f"jacobian must be one of {', '.join(JACOBIANS)}, got {value!r}")


def local_device() -> jax.Device:
    """Where an env's model and initial data live: this process's first device. MJX's default is
    `jax.devices()[0]`, which in a multi-process run (sra.distributed) belongs to process 0 only."""
    return jax.local_devices()[0]


def episode_stats_of(env) -> Tuple[EpisodeStat, ...]:
    """`return`, `length` and what the env declares (nothing for a plain brax env)."""
    declared = tuple(getattr(getattr(env, "unwrapped", env), "episode_stats", ()))
    return (RETURN, LENGTH) + tuple(s for s in declared if s.name not in ("return", "length"))


def signals_of(stats) -> Tuple[str, ...]:
    """The per-decision signals a set of stats sums, in a fixed order."""
    out = []
    for s in stats:
        for name in (s.total, s.per):
            if name is not None and name not in out:
                out.append(name)
    return tuple(out)


def loop_inputs_of(env) -> Dict[str, jax.Array]:
    """The env's declared loop inputs with their defaults ({} for a plain brax env)."""
    fn = getattr(getattr(env, "unwrapped", env), "loop_inputs", None)
    return dict(fn()) if fn is not None else {}


class MjxTask(Env):
    """Base of sra's MJX tasks: model, decision length, `dt`, non-finite check, episode clock, declarations."""

    episode_stats: Tuple[EpisodeStat, ...] = ()
    step_metrics: Tuple[str, ...] = ()
    """Per-decision signals `step` puts in `State.metrics`; `reset` puts them there too (zeros, except what describes
    the episode's start, e.g. a goal task's `goal`), since `lax.scan` needs the same structure from both."""
    flag_metrics: Tuple[str, ...] = ()
    """Those of `step_metrics` that are 0/1 flags (e.g. `touched`): a rollout's trajectory (sra.agent) holds them as
    booleans."""
    traced_params: Tuple[str, ...] = ()
    goal_conditioned = False
    carry_over = None
    """Optional hook `carry_over(prev, fresh) -> State` (see the module docstring); None: nothing carries over."""

    def __init__(self, config, mj_model: mujoco.MjModel):
        self.config = config
        self.mj_model = mj_model
        mj_model.opt.jacobian = JACOBIANS[getattr(config, "jacobian", "auto")]
        self.mjx_model = mjx.put_model(mj_model, device=local_device())

    # ------------------------------------------------------------------ brax Env interface
    @property
    def observation_size(self) -> int:
        """The observation's length, from the shapes of a `reset` (nothing runs; cached per env)."""
        size = self.__dict__.get("_observation_size")
        if size is None:
            size = self._observation_size = int(jax.eval_shape(self.reset, jax.random.PRNGKey(0)).obs.shape[-1])
        return size

    @property
    @abc.abstractmethod
    def action_size(self) -> int: ...

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def decision_substeps(self) -> int:
        """Physics steps per decision."""
        return int(self.config.substeps)

    @property
    def dt(self) -> float:
        """Seconds per decision."""
        return float(self.config.dt) * self.decision_substeps

    @property
    def fixed_episode_length(self) -> Optional[int]:
        """Decisions every episode lasts, if all do (else None)."""
        return None

    # ------------------------------------------------------------------ declarations
    def loop_inputs(self) -> Dict[str, jax.Array]:
        """What the training loop may write into `info['loop']`, with the defaults `reset` puts there."""
        return {}

    def default_params(self) -> Dict[str, jax.Array]:
        """{field: float32} of `traced_params` from the static config ({} without traced fields)."""
        return {}

    def with_params(self, state: State, params: Dict[str, jax.Array]) -> State:
        """`state` with the traced fields in `params` installed (merged into info['loop']['params'])."""
        check_known(params, self.traced_params, "traced env field(s)")
        loop = dict(state.info[LOOP])
        loop["params"] = dict(loop["params"], **{k: jnp.asarray(v, jnp.float32) for k, v in params.items()})
        info = dict(state.info, **{LOOP: loop})
        return state.replace(info=info, obs=self._obs(state.pipeline_state, info))

    # ------------------------------------------------------------------ rendering (sra.render)
    render_camera = None
    """The default view: a camera name of the model, a dict of `sra.render.free_camera` arguments, or None."""
    render_cameras: Dict[str, dict] = {}
    """Named free views (`sra.render.frames(camera=NAME)`)."""

    def render_scene(self, state: State) -> Dict[str, jax.Array]:
        """What a picture of `state` needs besides the joint positions (recorded by rollouts, jittable)."""
        return {}

    def render_model(self, model: mujoco.MjModel) -> mujoco.MjModel:
        """Prepare a copy of the CPU model for rendering (e.g. place target geoms)."""
        return model

    def render_frame(self, model: mujoco.MjModel, scene: Dict[str, np.ndarray], mjv_scene) -> None:
        """Per frame: called with mjv_scene None before the scene is built (change model colours) and again with
        the built `mujoco.MjvScene` (add markers with `add_sphere`)."""

    def zero_metrics(self) -> Dict[str, jax.Array]:
        return {k: jnp.float32(0.0) for k in self.step_metrics}

    # ------------------------------------------------------------------ the contract, kept by the base
    # An env writes only its task, `reset_task` and `step_task` (every built-in env does), and the base's `reset`
    # and `step` below keep the rest; one that overrides `reset` / `step` instead must keep the whole contract.
    def reset(self, rng: jax.Array) -> State:
        """`reset_task(key)`, then what the loop and the wrappers read and the task left out: `info['rng']` (a key
        of its own, split from `rng`), the episode clock `info['t']` = 0, `info['truncation']` = 0, the declared
        loop inputs' defaults under `info['loop']` (the task's own values kept) and zero `step_metrics` (the
        task's own kept). Called outside a trace (an eager reset), every leaf of the state is committed to the
        key's device: the physics' arrays already are and the clock's and metrics' constants would not be, so a
        jitted step would see another signature after its first call and compile again."""
        rng, key = jax.random.split(rng)
        state = self.reset_task(key)
        info = dict(state.info)
        info.setdefault("rng", rng)
        info.setdefault("t", jnp.int32(0))
        info.setdefault("truncation", jnp.float32(0.0))
        info[LOOP] = {**self.loop_inputs(), **dict(info.get(LOOP, {}))}
        metrics = {"nonfinite": jnp.float32(0.0), **self.zero_metrics(), **dict(state.metrics)}
        state = state.replace(info=info, metrics=metrics)
        if isinstance(rng, jax.core.Tracer):
            return state
        return jax.device_put(state, next(iter(rng.devices())))

    def step(self, state: State, action: jax.Array) -> State:
        """`step_task(state, action)` (its `done` says only whether the task ended the episode: a termination),
        then the episode clock: `info['t']` advances and wraps at `config.episode_length`, `info['truncation']`
        is 1 where the decision hit the limit (not where the task ended it), `done` is 1 at either. A decision that
        left the physics non-finite ends the episode with a zero observation and `nonfinite_reward` (0 unless the
        task says otherwise; `metrics['nonfinite']` says so). `step_task` sees `done` = 0: a task that never ends
        an episode itself may leave it alone (`state.replace(...)`), even on the decision after an auto-reset, whose
        state carries the finished episode's done = 1."""
        nxt = self.step_task(state.replace(done=jnp.zeros_like(state.done)), action)
        nonfinite = self.nonfinite(nxt.pipeline_state)
        t, truncated = self.clock(state.info, nonfinite, ended=nxt.done > 0)
        f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        info = dict(nxt.info, t=t, truncation=f32(truncated))
        metrics = dict(nxt.metrics, nonfinite=f32(nonfinite))
        done = f32((nxt.done > 0) | truncated | nonfinite)
        reward = jnp.where(nonfinite, self.nonfinite_reward(nxt), nxt.reward)
        return nxt.replace(obs=jnp.where(nonfinite, 0.0, nxt.obs), reward=f32(reward), done=done, info=info,
                           metrics=metrics)

    def nonfinite_reward(self, state: State) -> jax.Array:
        """The reward of a decision that left the physics non-finite (`state`: `step_task`'s result): 0. A task
        whose rewards are all <= 0 (a competence) overrides it, or a blow-up would pay the best reward there is."""
        return jnp.float32(0.0)

    def reset_task(self, key: jax.Array) -> State:
        """The task's own reset (with the base's `reset`): physics, observation and the task's info and metrics."""
        raise NotImplementedError(f"{type(self).__name__} must define reset (the whole contract) or reset_task "
                                  "(its task alone; the base keeps the rest)")

    def step_task(self, state: State, action: jax.Array) -> State:
        """The task's own step (with the base's `step`): physics, observation, reward, the task's metrics and
        `done` = 1 where the task ended the episode (a fall, say); the clock, truncation and NaN guard are the
        base's."""
        raise NotImplementedError(f"{type(self).__name__} must define step (the whole contract) or step_task "
                                  "(its task alone; the base keeps the rest)")

    def simulate(self, data: mjx.Data, xs=None, before=None, after=None):
        """A decision's physics: `decision_substeps` MJX steps (or one per row of `xs`) under one `lax.scan`.
        `before(data, x) -> data` runs ahead of each step (e.g. set `ctrl` from `x`); `after(prev, nxt) -> (nxt,
        out)` after it (e.g. clamp velocities, record a position: `mjx.step` runs the forward pass at the step's
        start, so `nxt`'s kinematics are `prev`'s pose). Returns (data, outs), outs None without `after`."""
        def body(d, x):
            nxt = mjx.step(self.mjx_model, d if before is None else before(d, x))
            return (nxt, None) if after is None else after(d, nxt)

        return jax.lax.scan(body, data, xs, length=None if xs is not None else self.decision_substeps)

    # ------------------------------------------------------------------ shared pieces
    @staticmethod
    def nonfinite(data: mjx.Data) -> jax.Array:
        """NaN/inf anywhere in the physics state's positions or velocities."""
        return ~(jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel)))

    def clock(self, info: dict, nonfinite: jax.Array, ended: jax.Array = False):
        """(t, truncated) after a decision: the clock wraps at `episode_length` (so an outer auto-reset that restores
        only physics and observation, as brax's and Playground's do, still ends every episode at the limit; sra's
        `AutoReset` resets it to 0 anyway), and the episode is truncated at the limit unless the decision went
        non-finite or `ended` it otherwise (a termination)."""
        length = self.config.episode_length
        t = info["t"] % length + 1
        return t, (t >= length) & ~nonfinite & ~jnp.asarray(ended)

    def _obs(self, data: mjx.Data, info: dict) -> jax.Array:
        raise NotImplementedError


def add_sphere(scene, pos, radius: float, rgba) -> None:
    """Draw a marker sphere into a built `mujoco.MjvScene` (a goal, say); nothing if the scene is full."""
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, np.asarray([radius, 0.0, 0.0]),
                        np.asarray(pos, np.float64), np.eye(3).reshape(-1), np.asarray(rgba, np.float32))
    scene.ngeom += 1


HELD_OUT_SEED = 20261216
"""The NumPy seed of `GoalTask.held_out_goals` (training keys are jax.random keys of the learner's seed)."""


class GoalTask(MjxTask):
    """An MJX task whose attempts aim at goals of a box Y (SAGG-RIAC's goal space)."""

    goal_conditioned = True
    action_joints: Tuple[int, ...] = ()
    """The joint group each action dimension drives (0 proximal ... distal): the maturational clock's grouping."""

    def __init__(self, config, mj_model: mujoco.MjModel):
        super().__init__(config, mj_model)
        self.goal_lower = np.asarray(config.goal_lower, np.float32)
        self.goal_upper = np.asarray(config.goal_upper, np.float32)
        self._glo, self._ghi = jnp.asarray(self.goal_lower), jnp.asarray(self.goal_upper)

    @property
    def goal_dim(self) -> int:
        return int(self.goal_lower.shape[0])

    @property
    def competence_kind(self) -> str:
        """How an attempt's competence is computed (`sra.goals.competence`)."""
        return self.config.competence

    @property
    def success_radius(self) -> float:
        """An attempt succeeds when `achieved` comes within this distance of the goal (the touch radius; the
        walker's `success_radius`): what held-out evaluations count."""
        cfg = self.config
        return float(cfg.touch_radius if hasattr(cfg, "touch_radius") else cfg.success_radius)

    def held_out_goals(self, n: int = 64, seed: int = HELD_OUT_SEED) -> np.ndarray:
        """[n, goal_dim] held-out goals for evaluation: uniform over the reachable part of Y, without those an
        attempt from the start (`achieved` after a reset) already touches. Drawn by a NumPy generator of their own
        `seed`, so they are fixed and independent of every training key (a training draw equals one with
        probability 0)."""
        rng = np.random.default_rng(seed)
        start = np.asarray(self.achieved(jax.jit(self.reset)(jax.random.PRNGKey(0))), np.float64)  # compiled:
        # an eager MJX reset dispatches op by op (the arm's ~3x slower, the walker's ~4x)
        out = np.zeros((0, self.goal_dim), np.float32)
        while len(out) < n:
            g = self.goal_lower + rng.random((8 * n, self.goal_dim)) * (self.goal_upper - self.goal_lower)
            keep = np.asarray(self.reachable(jnp.asarray(g, jnp.float32))) & \
                (np.linalg.norm(g - start, axis=-1) > self.success_radius)
            out = np.concatenate([out, g[keep].astype(np.float32)])
        return out[:n]

    @property
    def goals_per_episode(self) -> int:
        """At most this many attempts finish per episode (sizes the loop's attempt buffer)."""
        return int(getattr(self.config, "goals_per_episode", 1))

    def loop_inputs(self) -> Dict[str, jax.Array]:
        return {"goal_pending": jnp.zeros((self.goal_dim,), jnp.float32)}

    def uniform_goal(self, key: jax.Array) -> jax.Array:
        """A uniform draw in Y."""
        return self._glo + jax.random.uniform(key, (self.goal_dim,)) * (self._ghi - self._glo)

    def clip_goal(self, goal: jax.Array) -> jax.Array:
        return jnp.clip(jnp.asarray(goal, jnp.float32), self._glo, self._ghi)

    def after_reset(self, state: State) -> State:
        """Start the (freshly reset) episode at `info['loop']['goal_pending']` (kept over the reset by `AutoReset`)."""
        return self.with_goal(state, state.info[LOOP]["goal_pending"])

    @abc.abstractmethod
    def fixed_targets(self) -> np.ndarray:
        """[K, goal_dim] the fixed-targets baseline's goals."""

    @abc.abstractmethod
    def reachable(self, goal: jax.Array) -> jax.Array:
        """[..., goal_dim] -> [...]: inside the (estimated) reachable set."""

    @abc.abstractmethod
    def achieved(self, state: State) -> jax.Array:
        """[..., goal_dim]: where the attempt stands now in goal space (what evaluations compare to goals)."""

    @abc.abstractmethod
    def with_goal(self, state: State, goal: jax.Array) -> State:
        """A new attempt at `goal` (clipped into Y) from the current state; a fresh uniform pending goal is drawn."""
