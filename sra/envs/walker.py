"""An ant-like quadruped on MJX: joint-target actions (`Walker`) or one motor primitive per decision, reaching
goals in (displacement, heading change) space for SAGG-RIAC (`WalkerPrimitives`).

The body (xmls/walker.xml): a spherical torso on a free joint and four diagonal legs, each a hip (yaw, ±30°)
and a knee (30°..70°, positive bends the lower leg down), 4.8 kg in all, every hinge driven by a position servo
(kp 60 N·m/rad, kv 2 N·m·s/rad, ±15 N·m). Only the lower legs and the torso collide, and only with the floor.
Every episode starts from the same rest posture: the servos at their joints' centres, settled for 10 s on the
floor (CPU MuJoCo, once at construction), velocities zeroed; `reset_noise` > 0 perturbs it.

`Walker` (brax-ant-like): action [8] in [-1, 1] → each servo's target, its joint's centre + action × half its
range, held for `substeps` physics steps. Reward = forward_reward_weight × torso x-velocity + healthy_reward
(while upright) − ctrl_cost_weight × |action|². The episode terminates (done 1, truncation 0) when the torso
falls below `min_height` or its up axis tilts below `min_up`, and is truncated (done 1, truncation 1) after
`episode_length` decisions.

Energy penalty (`WalkerConfig.energy_penalty`, off by default): the walker then declares the loop input
`penalty_coef` (default 0.0), which the critical-period curriculum (`sra.curricula.PenaltyOnset`) sets to
`Hyper.penalty` from its onset on, and every decision's reward loses penalty_coef × energy, where energy is the
actuators' mechanical work over the decision, Σ_substeps dt · Σ_joints |τ_j · q̇_j| (J; `metrics['energy']`,
reported per decision as the episode statistic `energy`). Off, the program is the one without the field.

`WalkerPrimitives` (Baranes & Oudeyer's locomotion experiment, docs/walker.md): one
decision is one primitive period T = 2π/ω (`period_substeps` physics steps, under `lax.scan`), during which
servo i tracks q_i(t) = m_i + a_i·sin(ω·t + φ_i), t from 0 at the decision's start, clipped to the joint's
range. The action [24] in [-1, 1] is parameter-major: action[0:8] → offsets m_i = centre_i + offset_range ×
half_i × u, action[8:16] → amplitudes a_i = amplitude_range × half_i × u (signed: a negative amplitude is the
phase shifted by π), action[16:24] → phases φ_i = phase_range × u. Zero is the standing servo pose.

Outcome space (2-D, `goal_dim`): y = (d, Δψ) of the torso over the period, where
    d  = the torso's signed forward displacement along its heading at the period's start (metres), and
    Δψ = its heading change (radians, counter-clockwise positive), accumulated step by step over the period,
         so a turn of more than π is not wrapped;
and the heading ψ is the yaw of the torso's x axis projected onto the floor. Why this and not (dx, dy): the
outcome is then measured in the walker's own frame, so a primitive started from the same posture has the same
outcome wherever the walker stands and whichever way it faces (physics is invariant under planar motions),
which makes motor vector → outcome a function and the goal space independent of the absolute pose; d is
signed so that walking backwards and forwards are different outcomes (an unsigned |Δxy| would fold the space
onto d ≥ 0 and make half of any symmetric goal box unreachable by construction). Lateral drift is not part of
the outcome. Both coordinates are O(1) in their units over the reachable set (≈ ±1 m, ±2 rad), so neither
dominates the Euclidean competence.

Goals: as `goal_reacher.GoalReacher`. Every decision is one attempt; its goal is `info["goal"]`, and the next
decision's goal is `info["loop"]["goal_pending"]` (clipped into the box Y), which the training loop overwrites with the
sampler's draws before every step and `AutoReset` keeps across a reset for `after_reset`; nobody writing it
leaves a uniform draw in Y there. The default Y = [−2, 2] m × [−π, π] rad extends beyond reach on purpose.

Reward per decision: the attempt's competence Γ (`sra.goals.competence` of goal, outcome and start = (0, 0),
the outcome of doing nothing): 'normalized' −|y_g − y_f| / |y_g| in [−1, 0], or 'squared' −|y_g − y_f|².

Observations (float32, no absolute x, y or heading in the primitive env):

    idx     Walker [28]                              WalkerPrimitives [28]
    0       torso height                             the same
    1-3     world up axis in the torso frame (tilt)  the same
    4-11    joint angles (qpos order: per leg hip, knee; legs fl, fr, bl, br)
    12-19   joint velocities
    20-22   torso linear velocity in the heading frame (forward, left, up)
    23-25   torso angular velocity in the torso frame
    26-27   (cos ψ, sin ψ): the reward is along world x  goal (d, Δψ)

Non-finite physics (NaN/inf in qpos or qvel after a decision), as in the reacher: metrics['nonfinite'] = 1, the
env is done, the observation is zeros, the reward is 0 (`Walker`) or the competence of not moving
(`WalkerPrimitives`, whose attempt is not reported as done), and the metrics are those of a decision that did not
move the walker, so nothing non-finite reaches the learner or the goal sampler (the training loop stops the run
on the flag).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Tuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from sra import goals as G
from sra.envs.base import GOAL_RGBA, LOOP, EpisodeStat, GoalTask, MjxTask, add_sphere, check_jacobian, local_device

XML_PATH = os.path.join(os.path.dirname(__file__), "xmls", "walker.xml")
JOINTS = ("hip_fl", "knee_fl", "hip_fr", "knee_fr", "hip_bl", "knee_bl", "hip_br", "knee_br")
"""The hinges in qpos and actuator order."""
SETTLE_SECONDS = 10.0
"""Simulated time the rest posture settles on the floor before its velocities are zeroed (the slowest mode,
feet creeping outward as the knees take the load, has decayed to ~1e-6 m/s by then)."""

# Per-decision signals in `State.metrics`.
STEP_METRICS = (
    "forward_velocity",  # torso x velocity over the decision (m/s)
    "ctrl_cost",         # ctrl_cost_weight x |action|^2
    "displacement",      # |torso xy(t+1) - xy(t)| (EpisodeStats' distance moved)
    "fallen",            # 1.0 if the decision ended below min_height or tilted past min_up (terminates)
    "nonfinite",         # 1.0 if the physics went NaN/inf (the env is then done)
)
PRIMITIVE_METRICS = (
    "goal", "start", "outcome",  # [2] each: the attempt's goal, start (0, 0) and outcome (d, dpsi)
    "competence",                # Gamma(goal, outcome, start), sra.goals.competence
    "attempt_done",              # 1.0: this decision finished an attempt with finite physics (every one does)
    "reachable",                 # 1.0 if the goal lies in the approximate reachable set (`reachable`)
    "dist",                      # |goal - outcome|
    "touched",                   # 1.0 if dist <= success_radius (EpisodeStats counts it as a touch)
    "displacement",              # |torso xy(t+1) - xy(t)|
    "fallen",                    # 1.0 if the period ended fallen (diagnostic: no termination here)
    "nonfinite",
)
EPISODE_STATS = (
    EpisodeStat("forward_velocity", "forward_velocity", per="length", label="forward velocity (m/s)", headline=True),
    EpisodeStat("distance_moved", "displacement", per="length", label="torso distance moved per decision (m)"),
    EpisodeStat("falls", "fallen", label="falls per episode"),
)
ENERGY_METRICS = (
    "energy",            # the actuators' work over the decision: sum over substeps of dt sum_j |tau_j qdot_j| (J)
    "penalty",           # penalty_coef x energy: what the decision's reward lost (>= 0)
)
"""Per-decision signals the joint-action walker adds with `energy_penalty` on."""
ENERGY_STATS = (
    EpisodeStat("energy", "energy", per="length", label="actuator energy per decision (J)"),
    EpisodeStat("energy_penalty", "penalty", per="length", label="energy penalty per decision"),
)
PRIMITIVE_STATS = (
    EpisodeStat("touches", "touched", label="attempts within the success radius per episode", headline=True),
    EpisodeStat("distance_moved", "displacement", per="length", label="torso distance moved per attempt (m)"),
    EpisodeStat("distance_to_goal", "dist", per="length", label="distance of the outcome to the goal"),
)


@dataclasses.dataclass(frozen=True)
class WalkerConfig:
    """The quadruped and the joint-action locomotion task (brax ant's reward structure)."""

    dt: float = 0.01
    """Physics time step in seconds (the XML's)."""
    substeps: int = 5
    """Physics steps per decision, targets held (brax ant: 5 x 0.01 s)."""
    episode_length: int = 1000
    """Decisions per episode, then truncation."""
    forward_reward_weight: float = 1.0
    """Reward per m/s of torso velocity along world x."""
    healthy_reward: float = 0.05
    """Reward per decision while not fallen: small, so that standing still is not the optimum (brax ant: 1.0
    against its ~1 m/s gaits; here ~0.05 m/s of walking earns as much)."""
    ctrl_cost_weight: float = 0.01
    """Cost per decision: ctrl_cost_weight x |action|^2 (at most 0.08 for 8 saturated targets)."""
    min_height: float = 0.3
    """Fallen when the torso centre is below this (m). Standing: 0.458; the torso's radius is 0.25."""
    min_up: float = 0.0
    """Fallen when the z component of the torso's up axis drops below this (0: tilted past 90°)."""
    reset_noise: float = 0.05
    """Episode starts: joint angles + U(−n, n) rad (clipped to range) and joint velocities + n·N(0, 1) rad/s."""
    jacobian: str = "auto"
    """MJX's mass-matrix path: 'auto' (MuJoCo's choice: dense here), 'dense' or 'sparse' (see
    `sra.envs.reacher.ReacherConfig.jacobian`)."""
    energy_penalty: bool = False
    """Charge the actuators' energy (the locomotion critical period, sweeps/walker_critical_period.py): the env
    declares the loop input `penalty_coef` (default 0.0: `sra.curricula.PenaltyOnset` writes `Hyper.penalty` there
    from the onset on) and each decision's reward loses penalty_coef × energy, energy = Σ over the decision's
    substeps of dt · Σ_j |τ_j · q̇_j| in joules (τ_j the actuator's torque on hinge j, q̇_j its velocity, both at
    the substep's start: the power `mjx.step` integrates with), reported as `metrics['energy']` and the episode
    statistic `energy` (J per decision). Why mechanical work and not Σ action²: the reward already charges
    ctrl_cost_weight × |action|², and an action is a servo *target*, so |action|² costs holding a pose (standing
    with bent knees) as much as moving, while |τ·q̇| is zero for a body at rest and grows with how hard and how
    fast the joints move — the walker's counterpart of the reacher's movement penalty (hand displacement), and
    the positive-plus-negative work that locomotion studies use as the metabolic proxy of a gait (absolute
    work, since muscles and servos spend energy braking too). False: no loop input, no energy metrics, the
    reward as without the field — the program is the one this env compiled before the field existed."""

    def validate(self) -> "WalkerConfig":
        check_jacobian(self.jacobian)
        if not isinstance(self.energy_penalty, (bool, np.bool_)):
            raise ValueError(f"energy_penalty must be True or False, got {self.energy_penalty!r}")
        if not self.dt > 0:
            raise ValueError(f"dt must be > 0 seconds, got {self.dt!r}")
        for name in ("substeps", "episode_length"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        for name in ("healthy_reward", "ctrl_cost_weight", "reset_noise", "min_height"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not -1.0 <= self.min_up <= 1.0:
            raise ValueError(f"min_up is a cosine and must be in [-1, 1], got {self.min_up!r}")
        return self


@dataclasses.dataclass(frozen=True)
class WalkerPrimitivesConfig(WalkerConfig):
    """The body's fields are `WalkerConfig`'s (dt, min_height, min_up for the `fallen` metric, reset_noise,
    episode_length); the joint task's (substeps, forward_reward_weight, healthy_reward, ctrl_cost_weight) are
    unused, and `energy_penalty` must stay False (the primitive task's reward is the attempt's competence)."""

    episode_length: int = 1
    """Decisions (primitive periods, attempts) per episode. 1: every attempt starts from the rest posture, so
    the outcome is a function of the motor vector alone, as in the robot experiment. n > 1 chains primitives,
    each starting where the last one left the body. The episode's last decision terminates it (done 1,
    truncation 0): nothing is bootstrapped past the last attempt."""
    reset_noise: float = 0.0
    """Deterministic rest posture by default (see `episode_length`)."""
    omega: float = 2.0 * math.pi
    """Primitive angular frequency (rad/s), fixed; one decision lasts one period 2π/ω (1 s)."""
    offset_range: float = 1.0
    """Offsets m_i span centre_i ± offset_range × half_i (1: the joint's whole range)."""
    amplitude_range: float = 1.0
    """Amplitudes a_i span ± amplitude_range × half_i (targets beyond the joint's range are clipped)."""
    phase_range: float = math.pi
    """Phases φ_i span ± phase_range (π: every phase)."""
    goal_lower: Tuple[float, float] = (-2.0, -math.pi)
    """Lower corner of the goal box Y: (displacement m, heading change rad)."""
    goal_upper: Tuple[float, float] = (2.0, math.pi)
    """Upper corner of Y. With the defaults about 25% of Y lies in the reachable ellipse."""
    reach_displacement: float = 1.0
    """Semi-axis along d of the ellipse `reachable` tests (m). Estimated: random 1-s primitives from rest
    reach |d| ≤ 0.39 m; hill-climbing each of 16 directions of the outcome plane (CPU MuJoCo, 2 × 1200
    evaluations per direction) pushed the extremes to d = +0.87 / −0.95 m, and every point it found lies
    within the ellipse of semi-axes (0.95 m, 1.9 rad) to 2%; rounded up because the search had not converged."""
    reach_heading: float = 2.0
    """Semi-axis along Δψ of that ellipse (rad); the search found Δψ = +1.89 / −1.88 rad."""
    competence: str = "normalized"
    """'normalized': Γ = −|y_g − y_f| / |y_g| clipped to [−1, 0]; 'squared': −|y_g − y_f|²."""
    success_radius: float = 0.1
    """An attempt counts as a touch (metrics['touched']) when |y_g − y_f| ≤ this (m and rad mixed)."""

    @property
    def period_substeps(self) -> int:
        """Physics steps per decision: one primitive period 2π / (ω dt), rounded."""
        return int(round(2.0 * math.pi / (self.omega * self.dt)))

    @property
    def goals_per_episode(self) -> int:
        """Every decision is one attempt at one goal (the training loop sizes its attempt buffer from this)."""
        return self.episode_length

    def validate(self) -> "WalkerPrimitivesConfig":
        super().validate()
        if self.energy_penalty:
            raise ValueError(f"energy_penalty={self.energy_penalty!r}: walker_primitives has no energy penalty (its "
                             "reward is the attempt's competence); valid: False (the joint-action walker takes True)")
        if not self.omega > 0:
            raise ValueError(f"omega must be > 0 rad/s, got {self.omega!r}")
        if self.period_substeps < 4:
            raise ValueError(f"a primitive period 2π/omega = {2 * math.pi / self.omega:.4g} s spans only "
                             f"{self.period_substeps} physics steps of dt {self.dt!r}; lower omega or dt so that "
                             "it spans at least 4")
        for name in ("offset_range", "amplitude_range"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} is a fraction of each joint's half range and must be in [0, 1], "
                                 f"got {getattr(self, name)!r}")
        if not 0.0 <= self.phase_range <= math.pi:
            raise ValueError(f"phase_range must be in [0, pi] rad, got {self.phase_range!r}")
        lo, hi = np.asarray(self.goal_lower, float), np.asarray(self.goal_upper, float)
        if lo.shape != (2,) or hi.shape != (2,) or not np.all(lo < hi):
            raise ValueError(f"the goal box needs 2-D goal_lower < goal_upper (displacement, heading change); got "
                             f"{self.goal_lower!r}, {self.goal_upper!r}")
        for name in ("reach_displacement", "reach_heading", "success_radius"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.competence not in G.COMPETENCE_KINDS:
            raise ValueError(f"competence must be one of {G.COMPETENCE_KINDS}, got {self.competence!r}")
        return self


PRESETS = {"paper": {}}
"""`paper`: the defaults above (no paper fixes this task; brax ant's reward structure with a small alive term)."""
PRIMITIVE_PRESETS = {"paper": {}, "chained": {"episode_length": 5}}
"""`paper`: one primitive per episode from rest, as the robot experiment's attempts. `chained`: five
primitives per episode, each from where the last one left the walker."""


def load_model(config: WalkerConfig) -> mujoco.MjModel:
    model = mujoco.MjModel.from_xml_path(XML_PATH)
    model.opt.timestep = config.dt
    return model


def rest_data(model: mujoco.MjModel) -> mujoco.MjData:
    """The rest posture: servos at their joints' centres, the torso dropped from just above standing height and
    settled for SETTLE_SECONDS, then velocities zeroed and kinematics recomputed."""
    data = mujoco.MjData(model)
    centre = model.jnt_range[1:].mean(axis=1)
    data.qpos[2] = 0.5
    data.qpos[7:] = centre
    data.ctrl[:] = centre
    for _ in range(int(round(SETTLE_SECONDS / model.opt.timestep))):
        mujoco.mj_step(model, data)
    data.qvel[:] = 0.0
    data.time = 0.0
    mujoco.mj_forward(model, data)
    return data


def heading(xmat: jax.Array) -> jax.Array:
    """Yaw of a body's x axis projected onto the floor, from its rotation matrix [3, 3] (columns: body axes in
    the world frame). Undefined only with the x axis vertical."""
    return jnp.arctan2(xmat[1, 0], xmat[0, 0])


def wrap_angle(x: jax.Array) -> jax.Array:
    """x mapped into [−π, π)."""
    return (x + jnp.pi) % (2.0 * jnp.pi) - jnp.pi


class Walker(MjxTask):
    """The quadruped walking forward on joint-target actions (brax `Env` interface, MJX physics)."""

    episode_stats = EPISODE_STATS
    step_metrics = STEP_METRICS
    render_camera = "track"
    """The model's camera that follows the torso."""
    action_joints = (0, 1) * 4
    """Joint group each action dimension drives (0 hips, proximal; 1 knees, distal): the maturation wrapper's
    grouping, whose two command ranges (proximal, distal) the maturational clock opens."""

    def __init__(self, config: WalkerConfig = WalkerConfig()):
        config = config.validate()
        super().__init__(config, load_model(config))
        m = self.mj_model
        self._torso = m.body("torso").id
        lo, hi = m.jnt_range[1:, 0], m.jnt_range[1:, 1]
        self._lo, self._hi = jnp.asarray(lo, jnp.float32), jnp.asarray(hi, jnp.float32)
        self._centre = jnp.asarray((lo + hi) / 2, jnp.float32)
        self._half = jnp.asarray((hi - lo) / 2, jnp.float32)
        self._init_data = mjx.put_data(m, rest_data(m), device=local_device())
        if config.energy_penalty:  # declared per instance: with the field off the class's own declarations stand
            self.episode_stats = EPISODE_STATS + ENERGY_STATS
            self.step_metrics = STEP_METRICS + ENERGY_METRICS

    # ------------------------------------------------------------------ declarations
    def loop_inputs(self) -> dict:
        """With `energy_penalty`: the curriculum's `penalty_coef` (0.0 until its onset) besides what the other
        bases declare (nothing for `Walker`; `WalkerPrimitives` keeps `GoalTask`'s `goal_pending`)."""
        out = super().loop_inputs()
        if self.config.energy_penalty:
            out["penalty_coef"] = jnp.float32(0.0)
        return out

    # ------------------------------------------------------------------ the task (MjxTask keeps the contract)
    @property
    def action_size(self) -> int:
        return len(JOINTS)

    def reset_task(self, key: jax.Array) -> State:
        data = self._initial_data(key)
        return State(data, self._obs(data, {}), jnp.float32(0.0), jnp.float32(0.0), {}, {})

    def step_task(self, state: State, action: jax.Array) -> State:
        """The decision; `done` = 1 where the walker fell (a termination: `MjxTask.step` adds the time limit)."""
        cfg = self.config
        info = state.info
        u = jnp.clip(action, -1.0, 1.0)
        before = state.pipeline_state
        data = before.replace(ctrl=self._centre + self._half * u)
        if cfg.energy_penalty:
            data, energy = self._simulate_with_energy(data)
        else:
            data = self.simulate(data)[0]
        data = mjx.kinematics(self.mjx_model, data)  # positions after the last integration
        nonfinite = self.nonfinite(data)

        move = jnp.where(nonfinite, 0.0, data.xpos[self._torso, :2] - before.xpos[self._torso, :2])
        velocity = move[0] / self.dt
        fallen = self._fallen(data) & ~nonfinite
        ctrl_cost = cfg.ctrl_cost_weight * jnp.sum(u * u)
        reward = cfg.forward_reward_weight * velocity + jnp.where(fallen, 0.0, cfg.healthy_reward) - ctrl_cost
        if cfg.energy_penalty:
            energy = jnp.where(nonfinite, 0.0, energy)
            penalty = info[LOOP]["penalty_coef"] * energy
            reward = reward - penalty
        f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        metrics = dict(state.metrics)  # keys that outer wrappers added survive
        metrics.update({
            "forward_velocity": f32(velocity), "ctrl_cost": f32(ctrl_cost),
            "displacement": f32(jnp.linalg.norm(move)), "fallen": f32(fallen),
        })
        if cfg.energy_penalty:
            metrics.update({"energy": f32(energy), "penalty": f32(penalty)})
        return state.replace(pipeline_state=data, obs=self._obs(data, info), reward=f32(reward), done=f32(fallen),
                             metrics=metrics)

    def _simulate_with_energy(self, data: mjx.Data):
        """The decision's `substeps` physics steps (targets already in `ctrl`) and the actuators' energy over
        them, Σ_k dt · Σ_j |τ_j · q̇_j| (J): `mjx.step` runs the forward pass at the step's start state before
        integrating, so its `qfrc_actuator` (the servo torques in joint space, zero on the free joint) is the
        torque applied over the step, paired with the velocity of that same state."""
        dt = jnp.float32(self.config.dt)
        data, work = self.simulate(data, after=lambda d, nxt: (nxt, dt * jnp.sum(jnp.abs(nxt.qfrc_actuator * d.qvel))))
        return data, jnp.sum(work)

    # ------------------------------------------------------------------ pieces shared with WalkerPrimitives
    def _initial_data(self, key: jax.Array) -> mjx.Data:
        """The rest posture, with `reset_noise` on the joints (kinematics recomputed) when it is > 0."""
        data = self._init_data
        noise = self.config.reset_noise
        if noise <= 0:
            return data
        k_q, k_v = jax.random.split(key)
        joints = data.qpos[7:] + jax.random.uniform(k_q, (len(JOINTS),), minval=-noise, maxval=noise)
        qpos = data.qpos.at[7:].set(jnp.clip(joints, self._lo, self._hi))
        qvel = data.qvel.at[6:].add(noise * jax.random.normal(k_v, (len(JOINTS),)))
        return mjx.kinematics(self.mjx_model, data.replace(qpos=qpos, qvel=qvel))

    def _fallen(self, data: mjx.Data) -> jax.Array:
        up_z = data.xmat[self._torso, 2, 2]
        return (data.xpos[self._torso, 2] < self.config.min_height) | (up_z < self.config.min_up)

    def _body_obs(self, data: mjx.Data) -> jax.Array:
        """[26] the body, invariant to where the walker stands and which way it faces (indices 0-25 above)."""
        rot = data.xmat[self._torso]
        psi = heading(rot)
        c, s = jnp.cos(psi), jnp.sin(psi)
        v = data.qvel[0:3]  # free joint: world-frame linear velocity, then body-frame angular velocity
        v_heading = jnp.stack([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]])
        return jnp.concatenate([data.qpos[2:3], rot[2], data.qpos[7:], data.qvel[6:], v_heading, data.qvel[3:6]])

    def _obs(self, data: mjx.Data, info: dict) -> jax.Array:
        psi = heading(data.xmat[self._torso])
        return jnp.concatenate([self._body_obs(data), jnp.stack([jnp.cos(psi), jnp.sin(psi)])]).astype(jnp.float32)

    # ------------------------------------------------------------------ helpers for tests and rendering
    def torso_position(self, state: State) -> jax.Array:
        return state.pipeline_state.xpos[..., self._torso, :]


class WalkerPrimitives(Walker, GoalTask):
    """The quadruped reaching (displacement, heading change) goals with one motor primitive per decision."""

    episode_stats = PRIMITIVE_STATS
    step_metrics = PRIMITIVE_METRICS
    flag_metrics = ("touched",)
    action_joints = (0, 1) * 12
    """Each primitive parameter (offset, amplitude, phase) belongs to its joint's group (0 hips, 1 knees): under
    the maturational clock a group's command range r clips all three to ±r. For offsets and amplitudes that
    limits how far the joint moves from the standing pose; for phases it only narrows the joints' relative timing
    (to ±r·phase_range), not the size of the motion."""

    def __init__(self, config: WalkerPrimitivesConfig = WalkerPrimitivesConfig()):
        super().__init__(config)
        self._reach = jnp.asarray([config.reach_displacement, config.reach_heading], jnp.float32)
        self._times = jnp.arange(config.period_substeps, dtype=jnp.float32) * config.dt

    @property
    def action_size(self) -> int:
        return 3 * len(JOINTS)

    @property
    def decision_substeps(self) -> int:
        """Physics steps per decision: one primitive period."""
        return int(self.config.period_substeps)

    @property
    def fixed_episode_length(self) -> int:
        """Every episode lasts exactly `episode_length` decisions (falls do not end it; a NaN stops training): the
        training loop may reset on that schedule."""
        return self.config.episode_length

    def fixed_targets(self) -> np.ndarray:
        """[4, 2] the fixed-targets baseline's goals: half the reach forward, backward, turning left and right."""
        d, h = 0.5 * self.config.reach_displacement, 0.5 * self.config.reach_heading
        return np.asarray([[d, 0.0], [-d, 0.0], [0.0, h], [0.0, -h]], np.float32)

    def reachable(self, goal: jax.Array) -> jax.Array:
        """Inside the ellipse of semi-axes (reach_displacement, reach_heading) (an estimate of what one period
        from rest reaches; see the config): [..., 2] -> [...]."""
        return jnp.sum(jnp.square(goal / self._reach), axis=-1) <= 1.0

    def achieved(self, state: State) -> jax.Array:
        """Where the attempt stands in goal space, [..., 2]: the last decision's outcome ((0, 0) before any)."""
        return state.info["outcome"]

    def primitive_targets(self, action: jax.Array) -> jax.Array:
        """[period_substeps, 8] servo targets q_i(t_k) at t_k = k dt of the primitive `action` [24], clipped to
        the joints' ranges."""
        cfg = self.config
        u = jnp.clip(action, -1.0, 1.0).reshape(3, len(JOINTS))
        offset = self._centre + cfg.offset_range * self._half * u[0]
        amplitude = cfg.amplitude_range * self._half * u[1]
        phase = cfg.phase_range * u[2]
        q = offset + amplitude * jnp.sin(cfg.omega * self._times[:, None] + phase)
        return jnp.clip(q, self._lo, self._hi)

    # ------------------------------------------------------------------ the task (MjxTask keeps the contract)
    def reset_task(self, key: jax.Array) -> State:
        k_data, k_goal, k_pending = jax.random.split(key, 3)
        data = self._initial_data(k_data)
        goal = self.uniform_goal(k_goal)
        zero2 = jnp.zeros((2,), jnp.float32)
        info = {"goal": goal, "outcome": zero2, LOOP: {"goal_pending": self.uniform_goal(k_pending)}}
        metrics = {"goal": goal, "start": zero2, "outcome": zero2,
                   "competence": G.competence(goal, zero2, zero2, self.config.competence).astype(jnp.float32),
                   "reachable": self.reachable(goal).astype(jnp.float32)}
        return State(data, self._obs(data, info), jnp.float32(0.0), jnp.float32(0.0), metrics, info)

    def with_goal(self, state: State, goal: jax.Array) -> State:
        """A new attempt at `goal` [2] (clipped into Y) from the current posture; `info['outcome']` restarts at
        (0, 0)."""
        rng, key = jax.random.split(state.info["rng"])
        goal = self.clip_goal(goal)
        info = dict(state.info, rng=rng, goal=goal, outcome=jnp.zeros((2,), jnp.float32),
                    **{LOOP: dict(state.info[LOOP], goal_pending=self.uniform_goal(key))})
        return state.replace(obs=self._obs(state.pipeline_state, info), info=info)

    def step_task(self, state: State, action: jax.Array) -> State:
        """One primitive; `done` = 1 on the episode's last attempt (a termination, see below)."""
        cfg = self.config
        info = state.info
        before = state.pipeline_state

        # mjx.step runs the forward pass before integrating: xmat is the pose at each step's start.
        data, headings = self.simulate(before, self.primitive_targets(action), before=lambda d, target: d.replace(
            ctrl=target), after=lambda _, nxt: (nxt, heading(nxt.xmat[self._torso])))
        data = mjx.kinematics(self.mjx_model, data)  # the pose after the last integration
        nonfinite = self.nonfinite(data)

        headings = jnp.concatenate([headings, heading(data.xmat[self._torso])[None]])  # [period_substeps + 1]
        turn = jnp.sum(wrap_angle(jnp.diff(headings)))
        psi0 = headings[0]
        move = data.xpos[self._torso, :2] - before.xpos[self._torso, :2]
        forward = move[0] * jnp.cos(psi0) + move[1] * jnp.sin(psi0)
        start = jnp.zeros((2,), jnp.float32)
        outcome = jnp.where(nonfinite, start, jnp.stack([forward, turn]))
        goal = info["goal"]
        comp = G.competence(goal, outcome, start, cfg.competence)
        dist = jnp.linalg.norm(goal - outcome)

        # The episode's last attempt ends it as a termination, not a time-limit truncation: the episode *is* its
        # attempts (one from rest in the paper preset), nothing follows them, so PPO must not bootstrap a value of
        # the posture the last primitive left (a state no episode continues from) into that attempt's advantage.
        _, last = self.clock(info, nonfinite)
        # The next decision is the next attempt, at the pending goal. On the episode's last decision the pending
        # goal stays for `after_reset` to start the next episode with.
        retarget = ~last & ~nonfinite
        rng, key = jax.random.split(info["rng"])
        pending = info[LOOP]["goal_pending"]
        new_info = dict(info)
        new_info.update(
            rng=rng,
            goal=jnp.where(retarget, self.clip_goal(pending), goal),
            outcome=outcome,
            **{LOOP: dict(info[LOOP], goal_pending=jnp.where(retarget, self.uniform_goal(key), pending))},
        )
        f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        metrics = dict(state.metrics)
        metrics.update({
            "goal": goal, "start": start, "outcome": f32(outcome), "competence": f32(comp),
            "attempt_done": f32(~nonfinite), "reachable": f32(self.reachable(goal)), "dist": f32(dist),
            "touched": f32((dist <= cfg.success_radius) & ~nonfinite),
            "displacement": f32(jnp.where(nonfinite, 0.0, jnp.linalg.norm(move))),
            "fallen": f32(self._fallen(data) & ~nonfinite),
        })
        return state.replace(pipeline_state=data, obs=self._obs(data, new_info), reward=f32(comp), done=f32(last),
                             metrics=metrics, info=new_info)

    def nonfinite_reward(self, state: State) -> jax.Array:
        """A primitive that blew the physics up is rewarded as one that did not move (`step_task` set its outcome to
        the start): 0, the best competence, would reward the blow-up."""
        return state.reward

    def _obs(self, data: mjx.Data, info: dict) -> jax.Array:
        return jnp.concatenate([self._body_obs(data), info["goal"]]).astype(jnp.float32)

    # ------------------------------------------------------------------ rendering (sra.render)
    def render_scene(self, state: State) -> dict:
        data = state.pipeline_state
        return {"goal": state.info["goal"], "torso": data.xpos[..., self._torso, :],
                "heading": heading(data.xmat[..., self._torso, :, :])}

    def render_frame(self, model, scene: dict, mjv_scene) -> None:
        """The goal's displacement d drawn on the floor, d metres along the heading from where the torso stands."""
        if mjv_scene is not None:
            d, psi = float(scene["goal"][0]), float(scene["heading"])
            x, y = scene["torso"][:2] + d * np.asarray([np.cos(psi), np.sin(psi)])
            add_sphere(mjv_scene, (x, y, 0.05), 0.08, GOAL_RGBA)
