"""The serial response time task of de Kleijn et al. (2022) on an MJX arm.

`SequentialReacher` is the paper's task (docs/sequential_reacher.md): a two-segment arm, hanging from
a shoulder at the origin, is driven by world-frame body torques and must touch whichever of four targets is
active. After each touch no target is active for an inter-stimulus interval (ISI); then the next target of the
sequence appears. Touching pays max(0.7, 0.995ⁿ), n decisions after the target appeared; in the curriculum's
second lesson each decision also costs `penalty_coef × hand displacement`.

Units are Unity's (the original ran in Unity 2018.4 with ML-Agents 0.17); MuJoCo is z-up, so Unity's
(x, y, z) is (x, z, y) here. One *decision* is `substeps` (4) physics steps of dt 0.02 s with the action held.

Observation (37 float32 values, fixed once; checkpoints depend on the order):

    idx     content
    0-2     upper-arm position: segment centre relative to the shoulder (world frame)
    3-6     upper-arm orientation quaternion (w, x, y, z), world
    7-9     upper-arm angular velocity, world
    10-12   upper-arm linear velocity of the centre of mass, world
    13-25   the same 13 values for the forearm
    26-28   goal: active target position (during the ISI the last touched target stays here)
    29-31   hand position (`hand_obs` 'true'); with 'constant' the hand's fixed offset in the forearm's frame,
            the original code's `hand.transform.localPosition` (a bug)
    32-35   one-hot of the *next* target (the one after the current)
    36      1.0 while the ISI runs (a target was just touched), else 0.0

No env-side normalisation: the learner normalises.

What the training loop writes lives in `state.info["loop"]` (sra.envs.base): the movement-penalty coefficient
`penalty_coef` (a float per env, switched on by the curriculum at the onset; `reset` sets `config.move_penalty`) and
`params`, the fields a study varies per learner (`TRACED_PARAMS`: the ISI, how the penalty is charged, ISI
carry-over, the hand observation, torque scale, swing-rate cap), which `reset` fills from the static config and the
loop may overwrite per learner (`with_params`). `AutoReset` keeps the sub-dict and calls `carry_over(prev, fresh)`,
which lets an ISI in progress run on into the next episode as the original did.

Per-decision signals for episode statistics are in `state.metrics` (`STEP_METRICS`); the env declares which
per-episode statistics `sra.envs.wrappers.EpisodeStats` makes of them (`EPISODE_STATS`).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Optional, Sequence, Tuple, Union

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from sra.envs.base import ACTIVE_RGBA, INACTIVE_RGBA, LOOP, EpisodeStat, MjxTask, check_jacobian, local_device
from sra.envs.hinge_chain import HingeChain, check_dynamics

XML_PATH = os.path.join(os.path.dirname(__file__), "xmls", "reacher.xml")

# Per-decision signals in `State.metrics`; EpisodeStats sums them into per-episode statistics (EPISODE_STATS).
STEP_METRICS = (
    "touched",          # 1.0 if the active target was touched in this decision
    "response_time",    # decisions from target onset to touch (n + 1) when touched, else 0
    "displacement",     # |hand(t+1) - hand(t)| over the decision
    "dist_optimal",     # |hand(t+1) - optimal position| after the decision
    "isi",              # 1.0 if the decision was taken during the ISI
    "isi_dist_optimal",  # dist_optimal during ISI decisions, else 0
    "penalty",          # movement penalty charged this decision (>= 0)
    "nonfinite",        # 1.0 if the physics state went NaN/inf (the env is then done)
)
EPISODE_STATS = (
    EpisodeStat("touches", "touched", label="touches per episode", headline=True),
    EpisodeStat("response_time", "response_time", per="touched", pooled=True,
                label="response time (decisions)"),
    EpisodeStat("distance_moved", "displacement", per="length", label="distance moved per decision"),
    EpisodeStat("distance_to_optimal", "dist_optimal", per="length", label="distance to optimal position"),
    EpisodeStat("isi_distance_to_optimal", "isi_dist_optimal", per="isi", pooled=True,
                label="distance to optimal position during the ISI"),
)
"""The paper's per-episode quantities (Figures 3-6). Response time is pooled over an update's touches, and the ISI
distance over its ISI decisions: under the frame-reading presets many episodes hold no ISI at all (no touch, or a
carried-over ISI that ended before it), and averaging their per-episode value (0 for no ISI decision, before
2026-12-15) would pull the centering measure towards 0."""


@dataclasses.dataclass(frozen=True)
class ReacherConfig:
    """Static configuration of the sequential reacher. Sources in brackets: [paper], [code] (the Unity
    project), [spec] (docs/sequential_reacher.md's reading of both)."""

    torque_scale: float = 50.0
    """World-frame body torque per unit action [code; the upstream ML-Agents Reacher used 150]."""
    substeps: int = 4
    """Physics steps per decision, action held [code: decision period 4]."""
    dt: float = 0.02
    """Physics time step in seconds [code: Unity fixed timestep]."""
    episode_length: int = 1000
    """Decisions per episode, then truncation (not termination) [paper: 4000 physics steps]."""
    isi: int = 4167
    """Inter-stimulus interval in physics steps; lasts ceil(isi / substeps) decisions. The original counts it in
    rendered frames (`Time.frameCount`), and under mlagents-learn (time_scale 20, capture_frame_rate 60) one frame
    advances 1/3 s = 16.7 physics steps of 0.02 s (`FRAME_PHYSICS_STEPS`): the paper's "250 time steps" read as
    frames is 4167 physics steps (1042 decisions, longer than an episode) [paper + audit]; the code's 50
    frames are 833 [code]; 250 read as physics steps (sra before 2026-12-15) is the `realtime` preset."""
    touch_radius: float = 3.5
    """Touch when the hand centre is within this distance of the active target's centre
    [code: target radius 2.5 + hand radius 1.0]."""
    reward_decay: float = 0.995
    """Touch reward 1.0 * decay^n [paper]."""
    reward_floor: float = 0.7
    """Touch reward never falls below this [paper]."""
    move_penalty: float = 0.001
    """Lesson-2 movement-penalty coefficient; `reset` puts it in info['penalty_coef'] [paper and code]."""
    move_penalty_per: str = "physics_step"
    """'physics_step': the code's, which charges the last decision's displacement at each of its physics steps
    (`UpdateGoalPosition` runs in every `OnActionReceived`, i.e. every physics step; substeps x per decision)
    [code]; 'decision': coefficient x the decision's hand displacement once (one reading of the paper's "in
    each time step")."""
    isi_carry_over: bool = True
    """The original's episode reset (`OnEpisodeBegin`) resets the arm and redraws the active and next targets
    but not `justTouchedTarget` / `timeTargetTouched`: an ISI in progress runs on into the next episode (the
    ISI flag stays up, no target can be touched, and when it ends the next target appears) [code]. With an
    ISI as long as an episode this decides when targets appear. False: every episode starts with a target."""
    hand_obs: str = "true"
    """Observation 29-31: 'true' = the hand's world position (the paper's text); 'constant' = what the code
    observed by mistake, `hand.transform.localPosition`, the hand's fixed offset in the forearm's frame
    [code]."""
    angular_drag: float = 0.05
    """Unity angular drag of each segment, approximated as joint damping = drag x segment inertia [code]."""
    max_angular_velocity: float = 7.0
    """Unity 2018's Rigidbody.maxAngularVelocity default (rad/s), applied to each joint pair's swing rate
    after every physics step (verify). Besides matching Unity, it keeps the explicit integrator stable when
    a swing axis lines up with a segment's long axis (tiny inertia); 0 disables it."""
    sequence: Union[str, Tuple[int, ...]] = "random"
    """'random': a random sequence without immediate repeats [paper]. A tuple of target indices: a
    deterministic repeating sequence (e.g. (0, 1, 2, 3), or the length-10 sequence of the human study)."""
    random_phase: bool = True
    """Deterministic sequences start at a random position of the cycle at each episode."""
    target_probs: Optional[Tuple[float, ...]] = None
    """Random condition only: probability of each target (renormalised excluding the current); None =
    uniform [paper's discussion: the centering point should shift toward the more probable target]."""
    target_angles_deg: Tuple[float, ...] = (0.0, 90.0, 180.0, 270.0)
    """Targets at (r sin t, r cos t, height) [code]."""
    target_ring_radius: float = 8.0
    target_height: float = -8.0
    optimal_position: Tuple[float, float, float] = (0.0, 0.0, -8.0)
    """The centering point, equidistant from all targets [paper]."""
    action_clip: float = 1.0
    """Actions are clipped to [-action_clip, action_clip] before scaling [code]."""
    jacobian: str = "auto"
    """MJX's mass-matrix path (`sra.envs.base.JACOBIANS`): 'auto' (MuJoCo's choice: dense for this arm), 'dense'
    (a library Cholesky and two triangular solves per physics step: cuSOLVER / cuBLAS kernels on a GPU) or
    'sparse' (MJX's own LDL in plain array ops). The same physics to float rounding, not bitwise."""
    dynamics: str = "mjx"
    """The physics step: 'mjx' (MJX's general `mjx.step`) or 'analytic' (`sra.envs.hinge_chain`: this arm's
    dynamics derived by hand in a few fused array operations, far fewer kernels per step; `jacobian` then has no
    effect). The same physics to float rounding, not bitwise: opt-in, and recorded results use 'mjx'."""

    @property
    def num_targets(self) -> int:
        return len(self.target_angles_deg)

    @property
    def isi_decisions(self) -> int:
        return int(math.ceil(self.isi / self.substeps))

    def validate(self) -> "ReacherConfig":
        check_jacobian(self.jacobian)
        check_dynamics(self.dynamics)
        k = self.num_targets
        if k < 2:
            raise ValueError(f"target_angles_deg must give at least 2 targets, got {self.target_angles_deg!r}")
        for name in ("substeps", "episode_length"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if self.isi < 0:
            raise ValueError(f"isi must be >= 0 physics steps, got {self.isi!r}")
        if self.max_angular_velocity < 0:
            raise ValueError(f"max_angular_velocity must be >= 0 (0 = no cap), got {self.max_angular_velocity!r}")
        if self.dt <= 0:
            raise ValueError(f"dt must be > 0, got {self.dt!r}")
        if self.move_penalty_per not in PENALTY_PER:
            raise ValueError(
                f"move_penalty_per must be one of {', '.join(PENALTY_PER)}, got {self.move_penalty_per!r}")
        if self.hand_obs not in HAND_OBS:
            raise ValueError(f"hand_obs must be one of {', '.join(HAND_OBS)}, got {self.hand_obs!r}")
        if self.torque_scale < 0:
            raise ValueError(f"torque_scale must be >= 0, got {self.torque_scale!r}")
        if isinstance(self.sequence, str):
            if self.sequence != "random":
                raise ValueError(
                    f"sequence must be 'random' or a tuple of target indices, got {self.sequence!r}")
        else:
            seq = tuple(int(i) for i in self.sequence)
            if len(seq) < 2:
                raise ValueError(f"a deterministic sequence needs at least 2 entries, got {seq!r}")
            if any(i < 0 or i >= k for i in seq):
                raise ValueError(f"sequence entries must be target indices in 0..{k - 1}, got {seq!r}")
            repeats = [j for j in range(len(seq)) if seq[j] == seq[(j + 1) % len(seq)]]
            if repeats:
                raise ValueError(
                    f"sequence {seq!r} repeats a target immediately at position {repeats[0]} "
                    "(the cycle wraps around); a target never follows itself")
        if self.target_probs is not None:
            p = np.asarray(self.target_probs, dtype=np.float64)
            if p.shape != (k,) or np.any(p < 0) or not np.isclose(p.sum(), 1.0):
                raise ValueError(
                    f"target_probs must be {k} non-negative numbers summing to 1, got {self.target_probs!r}")
            if np.count_nonzero(p) < 2:
                raise ValueError(
                    f"target_probs {self.target_probs!r} must give at least two targets a chance "
                    "(a target never follows itself)")
        return self

    def targets(self) -> np.ndarray:
        """[num_targets, 3] target centres (z-up)."""
        t = np.deg2rad(np.asarray(self.target_angles_deg, dtype=np.float64))
        r = self.target_ring_radius
        return np.stack([r * np.sin(t), r * np.cos(t), np.full_like(t, self.target_height)], -1)


FRAME_PHYSICS_STEPS = (20.0 / 60.0) / 0.02
"""Physics steps per rendered frame under mlagents-learn: time_scale 20 / capture_frame_rate 60 = 1/3 s of game
time per frame, at Unity's fixed timestep of 0.02 s: 16.67 (docs/sequential_reacher.md). 4.17 decisions."""
PENALTY_PER = ("decision", "physics_step")
HAND_OBS = ("true", "constant")

PRESETS = {
    "paper": {},
    "unity": {"isi": 833, "hand_obs": "constant"},
    "realtime": {"isi": 250, "move_penalty_per": "decision", "isi_carry_over": False},
}
"""Env presets (docs/sequential_reacher.md, "Presets"):
- `paper` (default): the paper's text read in the original's units: ISI 250 frames = 4167 physics steps, the
  movement penalty charged at every physics step, ISI carry-over on, the true hand position observed.
- `unity`: the public code (rdekleijn/Sequential-Reacher e3b6cb8): ISI 50 frames = 833 physics steps, penalty
  per physics step, carry-over on, the constant hand observation.
- `realtime`: sra's `paper` values before 2026-12-15 (ISI 250 physics steps, penalty once per decision, no
  carry-over), kept for comparison: ~13 touches per episode where the paper had ~1.
Run directories written before the presets were renamed load with their old values (`LEGACY_PRESETS`)."""

PRESET_NOTES = {
    "paper": "the paper's text in the original's units: ISI 250 frames = 4167 physics steps",
    "unity": "the public code: ISI 833, constant hand observation",
    "realtime": "ISI 250 physics steps, sra's values before 2026-12-15",
}
"""One line per preset for `train.py --help`."""

LEGACY_PRESETS = {
    "paper": ("realtime", ()),
    "unity": ("realtime", (("isi", 42), ("move_penalty_per", "physics_step"))),
}
"""What a run directory written before 2026-12-15 (no `env_values` in its config.json) meant by its env preset:
(today's preset, overrides) giving the same values."""

TRACED_PARAMS = ("isi", "move_penalty_per", "isi_carry_over", "hand_obs", "torque_scale", "max_angular_velocity")
"""Fields a study may vary per learner inside one compiled program (`Hyper.env`): the env reads them from
`info["params"]`, numbers (`encode_params`): isi in physics steps, move_penalty_per 0 decision / 1 physics step,
isi_carry_over 0 / 1, hand_obs 0 true / 1 constant, torque_scale, max_angular_velocity (0 = no cap)."""


def encode_params(values: dict) -> dict:
    """{field: value} of `TRACED_PARAMS` (config values, strings allowed) -> {field: float}; ValueError names a
    field that cannot be traced or a value that is not valid."""
    out = {}
    for name, value in values.items():
        if name not in TRACED_PARAMS:
            raise ValueError(f"env field {name!r} cannot vary per learner (it fixes the program's shapes); fields "
                             f"that can: {', '.join(TRACED_PARAMS)}")
        choices = {"move_penalty_per": PENALTY_PER, "hand_obs": HAND_OBS}.get(name)
        if choices is not None and isinstance(value, str):
            if value not in choices:
                raise ValueError(f"{name} must be one of {', '.join(choices)}, got {value!r}")
            value = choices.index(value)
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"env field {name} needs a number, got {value!r}") from None
        if not np.isfinite(value) or value < 0 or (choices is not None or name == "isi_carry_over") and value not in (0, 1):
            raise ValueError(f"env field {name}={value!r} is out of range" + (
                f" (valid: {', '.join(choices)} or 0/1)" if choices else " (valid: 0 or 1)" if name == "isi_carry_over"
                else " (valid: >= 0)"))
        out[name] = value
    return out


def decode_params(values: dict) -> dict:
    """The inverse of `encode_params`, for reports: {field: config value}."""
    out = {}
    for name, value in values.items():
        choices = {"move_penalty_per": PENALTY_PER, "hand_obs": HAND_OBS}.get(name)
        if choices is not None:
            out[name] = choices[int(round(float(value)))]
        elif name == "isi_carry_over":
            out[name] = bool(round(float(value)))
        elif name == "isi":
            out[name] = int(round(float(value)))
        else:
            out[name] = float(value)
    return out


def config_params(config: "ReacherConfig") -> dict:
    """The traced fields' values of a static config, encoded."""
    return encode_params({name: getattr(config, name) for name in TRACED_PARAMS})


def _inertia_about_joint(model: mujoco.MjModel, body: int) -> float:
    return float(model.body_inertia[body][:2].max() + model.body_mass[body] * np.sum(model.body_ipos[body] ** 2))


def load_model(config: ReacherConfig) -> mujoco.MjModel:
    model = mujoco.MjModel.from_xml_path(XML_PATH)
    model.opt.timestep = config.dt
    # Unity's angular drag scales each body's angular velocity by (1 - drag dt) per step; joint damping of
    # drag x (segment inertia about the joint) is the same torque for a segment rotating about its joint.
    for joint in range(model.njnt):
        body = model.jnt_bodyid[joint]
        model.dof_damping[model.jnt_dofadr[joint]] = config.angular_drag * _inertia_about_joint(model, body)
    return model


class Arm:
    """The paper's two-segment arm, shared by the sequential reacher and the goal reacher: world-frame body torques
    held for `substeps` physics steps, Unity's swing-rate cap, the arm's 26 observation values."""

    action_joints = (0, 0, 1, 1)
    """Joint pair each action dimension drives (0 shoulder, proximal; 1 elbow, distal)."""

    def _init_arm(self) -> None:
        m = self.mj_model
        self._upper = m.body("upper_arm").id
        self._fore = m.body("forearm").id
        self._upper_geom = m.geom("upper_arm").id
        self._fore_geom = m.geom("forearm").id
        self._hand = m.site("hand").id
        # What `hand.transform.localPosition` read in the original: the hand's offset in the forearm's frame.
        self._hand_local = jnp.asarray(m.site_pos[self._hand], dtype=jnp.float32)
        # The arm always starts hanging straight down at rest, so the initial physics state is a constant:
        # resets cost a select, not a forward pass.
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        self._init_data = mjx.put_data(m, d, device=local_device())
        self._chain = HingeChain(m) if self.config.dynamics == "analytic" else None

    @property
    def action_size(self) -> int:
        return 4

    @property
    def fixed_episode_length(self) -> int:
        """Every episode ends by truncation after exactly this many decisions (or at a NaN, which stops
        training): the training loop may reset on that schedule (`Config.scheduled_resets`)."""
        return self.config.episode_length

    def _simulate(self, data: mjx.Data, action: jax.Array, torque_scale=None, max_angular_velocity=None):
        """One decision: `action` [4] clipped, scaled to world-frame body torques and held for `substeps`
        physics steps. Returns (data after the last step with kinematics recomputed, the hand after each
        physics step [substeps, 3] (the last is the final hand), nonfinite flag []). torque_scale and
        max_angular_velocity: traced values (the reacher's params); None = the static config's."""
        cfg = self.config
        torque_scale = cfg.torque_scale if torque_scale is None else torque_scale
        action = jnp.clip(action, -cfg.action_clip, cfg.action_clip) * torque_scale
        xfrc = jnp.zeros((self.mj_model.nbody, 6), jnp.float32)
        # Unity's (50 a0, 0, 50 a1) becomes MuJoCo's (50 a0, 50 a1, 0): Unity's y is up.
        xfrc = xfrc.at[self._upper, 3:5].set(action[:2]).at[self._fore, 3:5].set(action[2:])
        data = data.replace(xfrc_applied=xfrc)
        if self._chain is not None:
            return self._simulate_analytic(data, max_angular_velocity)

        def after(_, d):
            d = d.replace(qvel=self._clamp_swing_rate(d.qvel, max_angular_velocity))
            # mjx.step runs the forward pass before integrating: site_xpos is the state at this step's start.
            return d, d.site_xpos[self._hand]

        data, hands = self.simulate(data, after=after)
        # Positions after the last integration (the observation's and the touch test's final state).
        data = mjx.kinematics(self.mjx_model, data)
        hand = data.site_xpos[self._hand]
        # Hand after each physics step of the decision: the touch is tested at every one, as Unity's trigger.
        hands = jnp.concatenate([hands[1:], hand[None]], axis=0)
        return data, hands, self.nonfinite(data)

    def _simulate_analytic(self, data: mjx.Data, max_angular_velocity):
        """`_simulate`'s physics with `HingeChain` (config `dynamics='analytic'`): the same outputs, the data's
        kinematic fields filled by `HingeChain.fill_kinematics` (what `mjx.kinematics` writes) after the last step."""
        n = self.decision_substeps
        cap = lambda qd: self._clamp_swing_rate(qd, max_angular_velocity)  # noqa: E731
        qpos, qvel, hands = self._chain.simulate(data.qpos, data.qvel, data.xfrc_applied, n, after=cap,
                                                 body=int(self.mj_model.site_bodyid[self._hand]), local=self._hand_local)
        data = self._chain.fill_kinematics(data.replace(qvel=qvel, time=data.time + n * self.config.dt), qpos)
        hand = data.site_xpos[self._hand]
        hands = jnp.concatenate([hands[:-1], hand[None]], axis=0)
        return data, hands, self.nonfinite(data)

    def _clamp_swing_rate(self, qvel: jax.Array, cap=None) -> jax.Array:
        """Caps each segment's swing rate |(qdot_x, qdot_y)| (orthogonal axes) at max_angular_velocity (a traced
        `cap` if given; 0 = no cap)."""
        traced = cap is not None
        cap = self.config.max_angular_velocity if cap is None else cap
        if not traced and cap <= 0:
            return qvel
        pairs = qvel.reshape(2, 2)
        norm = jnp.linalg.norm(pairs, axis=-1, keepdims=True)
        scale = jnp.minimum(1.0, cap / jnp.maximum(norm, 1e-12))
        capped = (pairs * scale).reshape(4)
        return jnp.where(cap > 0, capped, qvel) if traced else capped

    def _body_velocities(self, data: mjx.Data):
        """World angular velocity and centre-of-mass linear velocity of both segments, from the joint axes
        and anchors of the last kinematics pass (serial hinges: omega = sum of axis_j * qdot_j)."""
        axis, anchor, qvel = data.xaxis, data.xanchor, data.qvel
        w_upper = axis[0] * qvel[0] + axis[1] * qvel[1]
        w_fore = w_upper + axis[2] * qvel[2] + axis[3] * qvel[3]
        shoulder, elbow = anchor[0], anchor[2]
        com_upper = data.xipos[self._upper]
        com_fore = data.xipos[self._fore]
        v_upper = jnp.cross(w_upper, com_upper - shoulder)
        v_elbow = jnp.cross(w_upper, elbow - shoulder)
        v_fore = v_elbow + jnp.cross(w_fore, com_fore - elbow)
        return w_upper, v_upper, w_fore, v_fore

    def _arm_obs(self, data: mjx.Data) -> list:
        """The arm's part of the observation (indices 0-25), as a list of arrays to concatenate."""
        w_upper, v_upper, w_fore, v_fore = self._body_velocities(data)
        shoulder = data.xanchor[0]
        return [data.geom_xpos[self._upper_geom] - shoulder, data.xquat[self._upper], w_upper, v_upper,
                data.geom_xpos[self._fore_geom] - shoulder, data.xquat[self._fore], w_fore, v_fore]

    # ------------------------------------------------------------------ helpers for tests and rendering
    def hand_position(self, state: State) -> jax.Array:
        return state.pipeline_state.site_xpos[..., self._hand, :]

    def with_qpos(self, state: State, qpos: Sequence[float], qvel: Optional[Sequence[float]] = None) -> State:
        """A copy of `state` with the arm moved to `qpos` (forward kinematics recomputed)."""
        data = state.pipeline_state.replace(
            qpos=jnp.asarray(qpos, jnp.float32),
            qvel=jnp.zeros(4, jnp.float32) if qvel is None else jnp.asarray(qvel, jnp.float32))
        data = mjx.kinematics(self.mjx_model, data)
        info = dict(state.info, hand=data.site_xpos[self._hand])
        return state.replace(pipeline_state=data, obs=self._obs(data, info), info=info)


class SequentialReacher(Arm, MjxTask):
    """The paper's arm and serial response time task, brax `Env` interface, MJX physics."""

    episode_stats = EPISODE_STATS
    step_metrics = STEP_METRICS
    flag_metrics = ("touched",)
    traced_params = TRACED_PARAMS

    def __init__(self, config: ReacherConfig = ReacherConfig()):
        config = config.validate()
        super().__init__(config, load_model(config))
        self._init_arm()
        self._targets = jnp.asarray(config.targets(), dtype=jnp.float32)
        self._optimal = jnp.asarray(config.optimal_position, dtype=jnp.float32)
        if isinstance(config.sequence, str):
            self._sequence = None
        else:
            self._sequence = jnp.asarray(config.sequence, dtype=jnp.int32)
        probs = config.target_probs or (1.0 / config.num_targets,) * config.num_targets
        self._log_probs = jnp.log(jnp.asarray(probs, dtype=jnp.float32))
        self._params = {k: jnp.float32(v) for k, v in config_params(config).items()}

    # ------------------------------------------------------------------ declarations
    def loop_inputs(self) -> dict:
        """The curriculum's movement-penalty coefficient (`reset` puts `config.move_penalty`) and this learner's
        traced fields (`TRACED_PARAMS`, from the static config)."""
        return {"penalty_coef": jnp.float32(self.config.move_penalty), "params": dict(self._params)}

    def default_params(self) -> dict:
        return dict(self._params)

    def encode_params(self, values: dict) -> dict:
        return encode_params(values)

    def decode_params(self, values: dict) -> dict:
        return decode_params(values)

    def carry_over(self, prev: State, fresh: State) -> State:
        """`AutoReset`'s hook: the fresh episode `fresh` that replaces the finished `prev`. With
        params['isi_carry_over'] an ISI in progress runs on (its decisions left and the ISI flag); the arm, the
        clock and the freshly drawn active/next targets are the new episode's, as the original's
        `OnEpisodeBegin` has them. The observation is recomputed under the kept params."""
        carry = fresh.info[LOOP]["params"]["isi_carry_over"] > 0.5
        isi_left = jnp.where(carry, prev.info["isi_left"], fresh.info["isi_left"]).astype(jnp.int32)
        info = dict(fresh.info, isi_left=isi_left)
        return fresh.replace(info=info, obs=self._obs(fresh.pipeline_state, info))

    # ------------------------------------------------------------------ the task (MjxTask keeps the contract)
    def reset_task(self, key: jax.Array) -> State:
        active, nxt, pos = self._first_targets(key)
        data = self._init_data
        hand = data.site_xpos[self._hand]
        info = {"active": active, "next": nxt, "seq_pos": pos, "n": jnp.int32(0), "isi_left": jnp.int32(0),
                "hand": hand, LOOP: self.loop_inputs()}
        return State(data, self._obs(data, info), jnp.float32(0.0), jnp.float32(0.0), {}, info)

    def step_task(self, state: State, action: jax.Array) -> State:
        cfg = self.config
        info = state.info
        params = info[LOOP]["params"]
        data, hands, nonfinite = self._simulate(state.pipeline_state, action, params["torque_scale"],
                                                params["max_angular_velocity"])
        hand = hands[-1]
        in_isi = info["isi_left"] > 0
        goal = self._targets[info["active"]]
        dist = jnp.linalg.norm(hands - goal, axis=-1)
        touched = (~in_isi) & jnp.any(dist < cfg.touch_radius) & ~nonfinite
        n = info["n"]
        touch_reward = jnp.maximum(cfg.reward_floor, cfg.reward_decay ** n.astype(jnp.float32))

        displacement = jnp.linalg.norm(hand - info["hand"])
        per = jnp.where(params["move_penalty_per"] > 0.5, jnp.float32(cfg.substeps), jnp.float32(1.0))
        penalty = info[LOOP]["penalty_coef"] * per * displacement
        reward = jnp.where(touched, touch_reward, 0.0) - penalty

        # Target bookkeeping: a touch starts the ISI; when the ISI ends the next target appears.
        isi_decisions = jnp.ceil(params["isi"] / cfg.substeps).astype(jnp.int32)
        isi_left = jnp.where(touched, isi_decisions, jnp.maximum(info["isi_left"] - 1, 0))
        rng, key = jax.random.split(info["rng"])
        appears = (in_isi & (isi_left == 0)) | (touched & (isi_decisions == 0))
        new_active, new_next, new_pos = self._advance(key, info["next"], info["seq_pos"])
        active = jnp.where(appears, new_active, info["active"])
        nxt = jnp.where(appears, new_next, info["next"])
        pos = jnp.where(appears, new_pos, info["seq_pos"])
        n = jnp.where(appears, 0, jnp.where(in_isi | touched, n, n + 1))

        dist_opt = jnp.linalg.norm(hand - self._optimal)
        new_info = dict(info)
        new_info.update(rng=rng, active=active, next=nxt, seq_pos=pos, n=n.astype(jnp.int32),
                        isi_left=isi_left.astype(jnp.int32), hand=hand)
        f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        metrics = dict(state.metrics)  # keys that outer wrappers (e.g. brax's) added survive
        metrics.update({
            "touched": f32(touched),
            "response_time": f32(jnp.where(touched, info["n"] + 1, 0)),
            "displacement": f32(displacement),
            "dist_optimal": f32(dist_opt),
            "isi": f32(in_isi),
            "isi_dist_optimal": f32(jnp.where(in_isi, dist_opt, 0.0)),
            "penalty": f32(penalty),
        })
        return state.replace(pipeline_state=data, obs=self._obs(data, new_info), reward=f32(reward),
                             done=jnp.float32(0.0), metrics=metrics, info=new_info)

    # ------------------------------------------------------------------ task pieces
    def _draw_excluding(self, key: jax.Array, exclude: jax.Array) -> jax.Array:
        logits = jnp.where(jnp.arange(self.config.num_targets) == exclude, -jnp.inf, self._log_probs)
        return jax.random.categorical(key, logits).astype(jnp.int32)

    def _first_targets(self, key: jax.Array):
        """(active, next, sequence position) at episode start."""
        if self._sequence is None:
            k1, k2 = jax.random.split(key)
            active = jax.random.categorical(k1, self._log_probs).astype(jnp.int32)
            return active, self._draw_excluding(k2, active), jnp.int32(0)
        length = self._sequence.shape[0]
        pos = (jax.random.randint(key, (), 0, length) if self.config.random_phase else jnp.int32(0))
        pos = pos.astype(jnp.int32)
        return self._sequence[pos], self._sequence[(pos + 1) % length], pos

    def _advance(self, key: jax.Array, nxt: jax.Array, pos: jax.Array):
        """The next target becomes active; draw the one after it."""
        if self._sequence is None:
            return nxt, self._draw_excluding(key, nxt), pos
        length = self._sequence.shape[0]
        pos = (pos + 1) % length
        return self._sequence[pos], self._sequence[(pos + 1) % length], pos

    def _obs(self, data: mjx.Data, info: dict) -> jax.Array:
        goal = self._targets[info["active"]]
        next_onehot = jax.nn.one_hot(info["next"], self.config.num_targets, dtype=jnp.float32)
        hand = data.site_xpos[self._hand]
        # hand_obs 'constant': the original's hand.transform.localPosition.
        hand = jnp.where(info[LOOP]["params"]["hand_obs"] > 0.5, self._hand_local, hand)
        obs = jnp.concatenate(self._arm_obs(data) + [
            goal, hand, next_onehot,
            (info["isi_left"] > 0).astype(jnp.float32)[None],
        ])
        return obs.astype(jnp.float32)

    # ------------------------------------------------------------------ rendering (sra.render)
    render_camera = "oblique"
    render_cameras = {"close": dict(azimuth=135.0, elevation=-20.0, distance=40.0, lookat=(0.0, 0.0, -3.0))}

    def render_scene(self, state: State) -> dict:
        return {"active": state.info["active"], "isi": state.info["isi_left"] > 0,
                "hand": state.pipeline_state.site_xpos[..., self._hand, :]}

    def render_model(self, model: mujoco.MjModel) -> mujoco.MjModel:
        """Put the target geoms (and the optimal point) where the config has them."""
        ids = self._target_geoms(model)
        model.geom_pos[ids] = self.config.targets()
        optimal = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "optimal")
        if optimal >= 0:
            model.geom_pos[optimal] = np.asarray(self.config.optimal_position, np.float64)
        return model

    def render_frame(self, model: mujoco.MjModel, scene: dict, mjv_scene) -> None:
        """The active target opaque green, the others translucent grey; all grey during the ISI."""
        if mjv_scene is None:
            ids = self._target_geoms(model)
            model.geom_rgba[ids] = INACTIVE_RGBA
            if not bool(scene["isi"]):
                model.geom_rgba[ids[int(scene["active"])]] = ACTIVE_RGBA

    def _target_geoms(self, model: mujoco.MjModel) -> np.ndarray:
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"target{i}") for i in range(self.config.num_targets)]
        missing = [i for i, g in enumerate(ids) if g < 0]
        if missing:
            raise ValueError(f"the env has {self.config.num_targets} targets but its model has no geom "
                             f"'target{missing[0]}' to draw target {missing[0]}")
        return np.asarray(ids)

    # ------------------------------------------------------------------ helpers for tests
    def target_positions(self) -> np.ndarray:
        return np.asarray(self._targets)
