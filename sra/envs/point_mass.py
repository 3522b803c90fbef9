"""A point mass reaching goals in the plane: the smallest goal task of the env contract (sra/envs/base.py).

It exists to show what a new env needs (ARCHITECTURE.md, "Add an env") and to test the contract cheaply: a 2-D
point mass on two slide joints (MJX, no gravity, no contacts), pushed by a force [2] in [-1, 1] x `force` newtons
held for `substeps` physics steps. Each episode is one attempt at a goal of the box Y = [-goal_extent,
goal_extent]²; the joints stop the mass at ±`reach` on each axis, so goals outside that square are unreachable.

Observation [8]: position (2), velocity (2), goal (2), goal − position (2).
Reward per decision: `touch_reward` on the first decision within `touch_radius` of the goal, minus
`distance_coef` × distance. The attempt's outcome is the closest position so far; its competence is
`sra.goals.competence` from the start (the origin).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from sra import goals as G
from sra.envs.base import GOAL_RGBA, LOOP, EpisodeStat, GoalTask, add_sphere, local_device

XML = """
<mujoco model="point_mass">
  <option timestep="{dt}" gravity="0 0 0"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" pos="0 0 -0.1" size="1.6 1.6 0.05" rgba="0.35 0.35 0.4 1" contype="0" conaffinity="0"/>
    <body name="mass">
      <joint name="x" type="slide" axis="1 0 0" range="-{reach} {reach}" limited="true" damping="{damping}"/>
      <joint name="y" type="slide" axis="0 1 0" range="-{reach} {reach}" limited="true" damping="{damping}"/>
      <geom type="sphere" size="0.08" mass="1" rgba="0.9 0.5 0.2 1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor joint="x" gear="{force}" ctrlrange="-1 1" ctrllimited="true"/>
    <motor joint="y" gear="{force}" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
"""

STEP_METRICS = ("goal", "competence", "attempt_done", "reachable", "dist", "touched", "displacement", "nonfinite")


@dataclasses.dataclass(frozen=True)
class PointMassConfig:
    dt: float = 0.02
    substeps: int = 4
    episode_length: int = 50
    force: float = 2.0
    """Newtons per unit action."""
    damping: float = 1.0
    reach: float = 1.0
    """The joints stop the mass at ±reach on each axis."""
    goal_extent: float = 1.5
    """Y = [-goal_extent, goal_extent]²: a quarter of it (reach 1, extent 1.5: 44 %) is reachable."""
    touch_radius: float = 0.1
    touch_reward: float = 1.0
    distance_coef: float = 0.1
    competence: str = "normalized"

    @property
    def goal_lower(self):
        return (-self.goal_extent, -self.goal_extent)

    @property
    def goal_upper(self):
        return (self.goal_extent, self.goal_extent)

    def validate(self) -> "PointMassConfig":
        for name in ("dt", "force", "reach", "goal_extent", "touch_radius"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("substeps", "episode_length"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if self.competence not in G.COMPETENCE_KINDS:
            raise ValueError(f"competence must be one of {G.COMPETENCE_KINDS}, got {self.competence!r}")
        return self


PRESETS = {"paper": {}}


class PointMass(GoalTask):
    """A point mass reaching goals in the plane (brax `Env` interface, MJX physics)."""

    step_metrics = STEP_METRICS
    flag_metrics = ("touched",)
    episode_stats = (EpisodeStat("touches", "touched", label="goals touched per episode", headline=True),
                     EpisodeStat("distance_to_goal", "dist", per="length", label="mean distance to the goal"))
    action_joints = (0, 1)

    def __init__(self, config: PointMassConfig = PointMassConfig()):
        config = config.validate()
        xml = XML.format(dt=config.dt, reach=config.reach, damping=config.damping, force=config.force)
        super().__init__(config, mujoco.MjModel.from_xml_string(xml))
        self._data0 = mjx.put_data(self.mj_model, mujoco.MjData(self.mj_model), device=local_device())

    @property
    def action_size(self) -> int:
        return 2

    @property
    def fixed_episode_length(self) -> int:
        return self.config.episode_length

    def fixed_targets(self) -> np.ndarray:
        r = 0.5 * self.config.reach
        return np.asarray([[r, 0.0], [0.0, r], [-r, 0.0], [0.0, -r]], np.float32)

    def reachable(self, goal: jax.Array) -> jax.Array:
        return jnp.all(jnp.abs(goal) <= self.config.reach, axis=-1)

    def achieved(self, state: State) -> jax.Array:
        return state.pipeline_state.qpos[..., :2]

    render_camera = dict(azimuth=90.0, elevation=-89.9, distance=4.0, lookat=(0.0, 0.0, 0.0))
    """Top-down."""

    def render_scene(self, state: State) -> dict:
        return {"goal": state.info["goal"]}

    def render_frame(self, model, scene: dict, mjv_scene) -> None:
        if mjv_scene is not None:
            add_sphere(mjv_scene, (*np.asarray(scene["goal"], float), 0.0), self.config.touch_radius, GOAL_RGBA)

    def reset_task(self, key: jax.Array) -> State:
        k_goal, k_pending = jax.random.split(key)
        goal = self.uniform_goal(k_goal)
        info = {"goal": goal, "best": jnp.linalg.norm(goal), "best_pos": jnp.zeros(2, jnp.float32),
                "touched": jnp.bool_(False), LOOP: {"goal_pending": self.uniform_goal(k_pending)}}
        return State(self._data0, self._obs(self._data0, info), jnp.float32(0.0), jnp.float32(0.0), {"goal": goal},
                     info)

    def with_goal(self, state: State, goal: jax.Array) -> State:
        rng, key = jax.random.split(state.info["rng"])
        goal = self.clip_goal(goal)
        pos = state.pipeline_state.qpos[:2]
        info = dict(state.info, rng=rng, goal=goal, best=jnp.linalg.norm(pos - goal), best_pos=pos,
                    touched=jnp.bool_(False),
                    **{LOOP: dict(state.info[LOOP], goal_pending=self.uniform_goal(key))})
        return state.replace(obs=self._obs(state.pipeline_state, info), info=info)

    def step_task(self, state: State, action: jax.Array) -> State:
        cfg, info = self.config, state.info
        before = state.pipeline_state
        data = before.replace(ctrl=jnp.clip(action, -1.0, 1.0))
        data = self.simulate(data)[0]
        nonfinite = self.nonfinite(data)
        pos, goal = data.qpos[:2], info["goal"]
        dist = jnp.linalg.norm(pos - goal)
        closer = dist < info["best"]
        best, best_pos = jnp.where(closer, dist, info["best"]), jnp.where(closer, pos, info["best_pos"])
        touched = ~info["touched"] & (dist < cfg.touch_radius) & ~nonfinite
        reward = jnp.where(touched, cfg.touch_reward, 0.0) - cfg.distance_coef * dist
        # The outcome is the closest point so far: the competence of the attempt as it stands.
        comp = G.competence(goal, best_pos, jnp.zeros(2), cfg.competence)
        _, truncated = self.clock(info, nonfinite)  # the attempt is the episode: it ends at the time limit
        f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        metrics = dict(state.metrics, goal=goal, competence=f32(comp), attempt_done=f32(truncated),
                       reachable=f32(self.reachable(goal)), dist=f32(dist), touched=f32(touched),
                       displacement=f32(jnp.linalg.norm(pos - before.qpos[:2])))
        info = dict(info, best=best, best_pos=best_pos, touched=info["touched"] | touched)
        return state.replace(pipeline_state=data, obs=self._obs(data, info), reward=f32(reward),
                             done=jnp.float32(0.0), metrics=metrics, info=info)

    def _obs(self, data: mjx.Data, info: dict) -> jax.Array:
        pos, vel, goal = data.qpos[:2], data.qvel[:2], info["goal"]
        return jnp.concatenate([pos, vel, goal, goal - pos]).astype(jnp.float32)
