"""The goal-conditioned arm: the sequential reacher's physics, a continuous 3-D goal per attempt.

`GoalReacher` reuses `SequentialReacher`'s arm (model, world-frame torques, substeps, swing-rate cap, the arm's
observation) and replaces its task: each episode the hand must reach a goal drawn from a box Y that on purpose
extends beyond the arm's reach (13.02 from the shoulder), as in SAGG-RIAC's experiments (Baranes & Oudeyer
2013; docs/sagg.md). With `goals_per_episode` > 1 a touch ends the attempt and the next goal appears.

Where goals come from: `info["loop"]["goal_pending"]` holds the goal of the next attempt. The training loop overwrites it
with sampler draws before every env step; `AutoReset` keeps it across the reset and calls `after_reset`, which
starts the new episode at that goal. Nobody writing it leaves a fresh uniform draw there (made at every reset and
retarget), so the env also runs alone with uniform goals in Y. Goals are clipped into Y.

Observation (35 float32 values):

    idx     content
    0-25    the arm, as in the sequential reacher (segment centres, quaternions, angular and linear velocities)
    26-28   goal position (where the sequential reacher has its active target)
    29-31   hand position
    32-34   goal − hand

Reward per decision, three terms with their scales in the config: `touch_reward` on the attempt's first decision
with the hand within `touch_radius` of the goal (tested at every physics step), plus `near_reward` on every decision
with the hand within it (0 by default), minus `distance_coef × |goal − hand|` (dense shaping; 0 = sparse), minus
the curriculum's movement penalty `info["loop"]["penalty_coef"] × displacement`.

Per-decision `metrics` (on the decision that ends an attempt they describe the finished attempt):
    goal [3], start [3] (hand when the attempt began), outcome [3] (closest or final hand, `outcome`),
    competence [] (Γ of the outcome so far, `sra.goals.competence`), attempt_done [] (1.0 when this decision ended
    an attempt with finite physics: the episode's time limit, or a touch that retargets), reachable []
    (|goal| ≤ reach), dist [] (|goal − hand| after the decision), touched, displacement, penalty, nonfinite.
"""

from __future__ import annotations

import dataclasses
from typing import Tuple

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State

from sra import goals as G
from sra.envs.base import GOAL_RGBA, LOOP, EpisodeStat, GoalTask, add_sphere
from sra.envs.reacher import Arm, ReacherConfig, load_model

STEP_METRICS = ("goal", "start", "outcome", "competence", "attempt_done", "reachable", "dist", "touched",
                "displacement", "penalty", "nonfinite")
OUTCOMES = ("closest", "final")
EPISODE_STATS = (
    EpisodeStat("touches", "touched", label="goals touched per episode", headline=True),
    EpisodeStat("distance_moved", "displacement", per="length", label="distance moved per decision"),
    EpisodeStat("distance_to_goal", "dist", per="length", label="mean distance to the goal per decision"),
)


@dataclasses.dataclass(frozen=True)
class GoalReacherConfig(ReacherConfig):
    """The arm's fields are `ReacherConfig`'s (torque_scale, substeps, dt, angular_drag, max_angular_velocity,
    action_clip, move_penalty, episode_length, touch_radius); the sequential task's (isi, sequence, target_probs,
    reward_decay, reward_floor, optimal_position) are unused, except that the fixed-targets baseline aims at
    `targets()`, the paper's four."""

    episode_length: int = 100
    """Decisions per episode, then truncation."""
    touch_radius: float = 2.0
    """A touch: the hand centre within this distance of the goal at any physics step."""
    move_penalty: float = 0.0
    """Movement-penalty coefficient `reset` puts in info['loop']['penalty_coef'] (the loop's curriculum overwrites it)."""
    goal_lower: Tuple[float, float, float] = (-16.0, -16.0, -20.0)
    """Lower corner of the goal box Y (world frame, shoulder at the origin, z up)."""
    goal_upper: Tuple[float, float, float] = (16.0, 16.0, 4.0)
    """Upper corner of Y. With the defaults about 27% of Y lies within reach."""
    goals_per_episode: int = 1
    """1: one goal per episode. n > 1: a touch ends the attempt and the next goal (info['loop']['goal_pending']) appears,
    up to n goals per episode; the last stays until the episode ends."""
    outcome: str = "closest"
    """The attempt's outcome y_f: 'closest' hand position to the goal so far, or the 'final' one."""
    competence: str = "normalized"
    """'normalized': Γ = −|y_g − y_f| / |y_start − y_g| clipped to [−1, 0]; 'squared': −|y_g − y_f|²."""
    touch_reward: float = 1.0
    """Paid once per attempt, on the decision of its first touch."""
    near_reward: float = 0.0
    """Paid on every decision in which the hand is within `touch_radius` of the goal at some physics step
    ("success while near", the sparse reward of goal-conditioned RL benchmarks such as JaxGCRL's); 0 = off."""
    distance_coef: float = 0.01
    """Dense shaping: −distance_coef × |goal − hand| every decision."""
    hand_velocity_obs: bool = False
    """Append the hand's world velocity (3 values, from the joint velocities) to the observation (35 -> 38): the
    arm's observation has the segments' velocities but not the hand's, which a reach toward a goal acts on."""

    def validate(self) -> "GoalReacherConfig":
        super().validate()
        lo, hi = np.asarray(self.goal_lower, float), np.asarray(self.goal_upper, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(lo < hi):
            raise ValueError(f"goal box needs 3-D goal_lower < goal_upper; got {self.goal_lower!r}, {self.goal_upper!r}")
        if int(self.goals_per_episode) < 1:
            raise ValueError(f"goals_per_episode must be >= 1, got {self.goals_per_episode!r}")
        if self.outcome not in OUTCOMES:
            raise ValueError(f"outcome must be one of {OUTCOMES}, got {self.outcome!r}")
        if self.competence not in G.COMPETENCE_KINDS:
            raise ValueError(f"competence must be one of {G.COMPETENCE_KINDS}, got {self.competence!r}")
        if self.touch_radius <= 0 or self.distance_coef < 0 or self.near_reward < 0 or self.touch_reward < 0:
            raise ValueError(f"touch_radius must be > 0 and touch_reward, near_reward, distance_coef >= 0; got "
                             f"{self.touch_radius!r}, {self.touch_reward!r}, {self.near_reward!r}, "
                             f"{self.distance_coef!r}")
        return self


PRESETS = {"paper": {}}


class GoalReacher(Arm, GoalTask):
    """The sequential reacher's arm reaching continuous goals (brax `Env` interface, MJX physics)."""

    episode_stats = EPISODE_STATS
    step_metrics = STEP_METRICS
    flag_metrics = ("touched",)

    def __init__(self, config: GoalReacherConfig = GoalReacherConfig()):
        config = config.validate()
        super().__init__(config, load_model(config))
        self._init_arm()
        m = self.mj_model
        # Shoulder-to-elbow plus elbow-to-hand: 7.02 + 6.0 = 13.02 for the paper's arm.
        self.reach = float(np.linalg.norm(m.body_pos[self._fore]) + np.linalg.norm(m.site_pos[self._hand]))
        self._lo, self._hi = self._glo, self._ghi

    def loop_inputs(self) -> dict:
        """The goal sampler's `goal_pending` and the curriculum's movement-penalty coefficient."""
        return {"goal_pending": jnp.zeros((3,), jnp.float32), "penalty_coef": jnp.float32(self.config.move_penalty)}

    def fixed_targets(self) -> np.ndarray:
        """[4, 3] the sequential task's targets: the fixed-targets baseline's goals."""
        return self.config.targets().astype(np.float32)

    def reachable(self, goal: jax.Array) -> jax.Array:
        """|goal| ≤ reach (from the shoulder, the origin): [..., 3] -> [...]."""
        return jnp.linalg.norm(goal, axis=-1) <= self.reach

    def achieved(self, state: State) -> jax.Array:
        """Where the attempt stands now in goal space, [..., 3]: the hand (what evaluations compare to goals)."""
        return state.info["hand"]

    # ------------------------------------------------------------------ the task (MjxTask keeps the contract)
    def reset_task(self, key: jax.Array) -> State:
        k_goal, k_pending = jax.random.split(key)
        data = self._init_data
        hand = data.site_xpos[self._hand]
        goal = self.uniform_goal(k_goal)
        info = {"goal": goal, "start": hand, "best_pos": hand, "best_dist": jnp.linalg.norm(hand - goal),
                "touched": jnp.bool_(False), "attempt": jnp.int32(0), "hand": hand,
                LOOP: {"goal_pending": self.uniform_goal(k_pending)}}
        metrics = {"goal": goal, "start": hand, "outcome": hand,
                   "competence": G.competence(goal, hand, hand, self.config.competence).astype(jnp.float32),
                   "reachable": self.reachable(goal).astype(jnp.float32)}
        return State(data, self._obs(data, info), jnp.float32(0.0), jnp.float32(0.0), metrics, info)

    def with_goal(self, state: State, goal: jax.Array) -> State:
        """A new attempt at `goal` [3] (clipped into Y) from the current hand position."""
        info = state.info
        rng, key = jax.random.split(info["rng"])
        hand = info["hand"]
        goal = self.clip_goal(goal)
        info = dict(info, rng=rng, goal=goal, start=hand, best_pos=hand,
                    best_dist=jnp.linalg.norm(hand - goal), touched=jnp.bool_(False),
                    **{LOOP: dict(info[LOOP], goal_pending=self.uniform_goal(key))})
        return state.replace(obs=self._obs(state.pipeline_state, info), info=info)

    def step_task(self, state: State, action: jax.Array) -> State:
        cfg = self.config
        info = state.info
        data, hands, nonfinite = self._simulate(state.pipeline_state, action)
        hand = hands[-1]
        goal = info["goal"]

        dists = jnp.linalg.norm(hands - goal, axis=-1)  # [substeps]
        k = jnp.argmin(dists)
        closer = dists[k] < info["best_dist"]
        best_dist = jnp.where(closer, dists[k], info["best_dist"])
        best_pos = jnp.where(closer, hands[k], info["best_pos"])
        touched = ~info["touched"] & (dists[k] < cfg.touch_radius) & ~nonfinite
        dist = dists[-1]
        displacement = jnp.linalg.norm(hand - info["hand"])
        penalty = info[LOOP]["penalty_coef"] * displacement
        near = (dists[k] < cfg.touch_radius) & ~nonfinite
        reward = (jnp.where(touched, cfg.touch_reward, 0.0) + jnp.where(near, cfg.near_reward, 0.0)
                  - cfg.distance_coef * dist - penalty)

        outcome = best_pos if cfg.outcome == "closest" else hand
        comp = G.competence(goal, outcome, info["start"], cfg.competence)
        _, truncated = self.clock(info, nonfinite)  # whether `MjxTask.step` will end the episode at the limit
        retarget = touched & (info["attempt"] + 1 < cfg.goals_per_episode) & ~truncated
        attempt_done = truncated | retarget

        # A touch that retargets starts the next attempt at the pending goal, from where the hand is now.
        rng, key = jax.random.split(info["rng"])
        pending = info[LOOP]["goal_pending"]
        new_goal = self.clip_goal(pending)
        next_goal = jnp.where(retarget, new_goal, goal)
        new_info = dict(info)
        new_info.update(
            rng=rng,
            goal=next_goal,
            start=jnp.where(retarget, hand, info["start"]),
            best_pos=jnp.where(retarget, hand, best_pos),
            best_dist=jnp.where(retarget, jnp.linalg.norm(hand - new_goal), best_dist),
            touched=jnp.where(retarget, False, info["touched"] | touched),
            attempt=(info["attempt"] + retarget).astype(jnp.int32),
            hand=hand,
            **{LOOP: dict(info[LOOP], goal_pending=jnp.where(retarget, self.uniform_goal(key), pending))},
        )
        f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        metrics = dict(state.metrics)
        metrics.update({
            "goal": goal, "start": info["start"], "outcome": f32(outcome), "competence": f32(comp),
            "attempt_done": f32(attempt_done), "reachable": f32(self.reachable(goal)), "dist": f32(dist),
            "touched": f32(touched), "displacement": f32(displacement), "penalty": f32(penalty),
        })
        return state.replace(pipeline_state=data, obs=self._obs(data, new_info), reward=f32(reward),
                             done=jnp.float32(0.0), metrics=metrics, info=new_info)

    # ------------------------------------------------------------------ rendering (sra.render)
    render_camera = "oblique"
    render_cameras = {"close": dict(azimuth=135.0, elevation=-20.0, distance=45.0, lookat=(0.0, 0.0, -6.0))}

    def render_scene(self, state: State) -> dict:
        return {"goal": state.info["goal"]}

    def render_frame(self, model, scene: dict, mjv_scene) -> None:
        """The sequential task's targets hidden; the goal a green sphere of the touch radius."""
        if mjv_scene is None:
            for i in range(model.ngeom):
                if model.geom(i).name.startswith("target") or model.geom(i).name == "optimal":
                    model.geom_rgba[i, 3] = 0.0
        else:
            add_sphere(mjv_scene, scene["goal"], self.config.touch_radius, GOAL_RGBA)

    def _obs(self, data, info: dict) -> jax.Array:
        hand = data.site_xpos[self._hand]
        goal = info["goal"]
        extra = [self.hand_velocity(data)] if self.config.hand_velocity_obs else []
        return jnp.concatenate(self._arm_obs(data) + [goal, hand, goal - hand] + extra).astype(jnp.float32)

    def hand_velocity(self, data) -> jax.Array:
        """[3] the hand's world velocity: the forearm's centre-of-mass velocity plus its rotation about it."""
        _, _, w_fore, v_fore = self._body_velocities(data)
        return v_fore + jnp.cross(w_fore, data.site_xpos[self._hand] - data.xipos[self._fore])


def held_out_goals(env: GoalReacher, n: int = 32, seed: int = 0, inner: float = 3.0, margin: float = 1.0) -> np.ndarray:
    """[n, 3] held-out reachable goals: uniform in Y (seeded, so fixed) and at distance [inner, reach − margin]
    from the shoulder."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        g = env.goal_lower + rng.random((4 * n, 3)) * (env.goal_upper - env.goal_lower)
        r = np.linalg.norm(g, axis=1)
        out.extend(g[(r >= inner) & (r <= env.reach - margin)])
    return np.asarray(out[:n], np.float32)
