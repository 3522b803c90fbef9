"""Environments for goal babbling: a motor command m in a box maps to an outcome s in a box.

`PlanarArm` is explauto's `simple_arm` (flowersteam/explauto, explauto/environment/simple_arm/): an n-joint planar
arm whose command is the vector of joint angles, whose outcome is the hand position, lengths l_i ∝ ratio^−i
normalised to a total length of 1, Gaussian noise of σ `noise` on the hand position, and the
outcome clipped into the sensory box (explauto's `Agent.sensory_primitive`). Its five configurations are
`ARM_PRESETS` (names and values from explauto's simple_arm/__init__.py), plus `bo2013`, a higher-DOF arm in the
spirit of Baranes & Oudeyer 2013's experiment 1 (see its docstring).

`WalkerOutcome` is the MJX walker's motor primitive as an (expensive) environment: one period of the 24-D
oscillators from the rest posture → (forward displacement, heading change) of the torso
(`sra.envs.walker.WalkerPrimitives`), the slides' locomotion experiment f(M) = (Δd, Δa).

Every environment is a frozen dataclass (static under jit) with
    m_lower, m_upper [Dm], s_lower, s_upper [Ds]   the boxes (NumPy)
    execute(key, m) -> s                          the (noisy) outcome of command m, m clipped into its box
    reachable(s) -> bool                          inside the (estimated) reachable set
    sample_reachable(key, n) -> [n, Ds]           a test set of reachable outcomes
"""

from __future__ import annotations

import dataclasses
import math
from typing import Dict, Tuple

import jax
import jax.numpy as jnp
import numpy as np


def arm_lengths(n_joints: int, ratio: float) -> np.ndarray:
    """explauto's segment lengths: l_0 = 1, l_i = l_{i−1} / ratio, normalised to sum to 1."""
    lengths = ratio ** -np.arange(n_joints, dtype=np.float64)
    return lengths / lengths.sum()


def forward_kinematics(angles, lengths) -> jax.Array:
    """Hand position [..., 2] of a planar arm: joint i's absolute angle is the sum of angles[..., :i+1]."""
    a = jnp.cumsum(angles, axis=-1)
    return jnp.stack([jnp.sum(jnp.cos(a) * lengths, -1), jnp.sum(jnp.sin(a) * lengths, -1)], -1)


def joint_positions(angles, lengths) -> jax.Array:
    """[..., n + 1, 2] positions of the base (0, 0), every joint after it, and the hand (for drawing)."""
    a = jnp.cumsum(angles, axis=-1)
    pts = jnp.cumsum(jnp.stack([jnp.cos(a) * lengths, jnp.sin(a) * lengths], -1), axis=-2)
    return jnp.concatenate([jnp.zeros_like(pts[..., :1, :]), pts], axis=-2)


@dataclasses.dataclass(frozen=True)
class PlanarArm:
    """An n-joint planar arm (explauto's `SimpleArmEnvironment`). Command: joint angles in [−m_max, m_max]^n (rad,
    each relative to the previous segment); outcome: the hand (x, y) + N(0, noise²), clipped into the box
    [s_lower, s_upper]. Total length 1, base at the origin, angles 0 = stretched along +x."""

    n_joints: int = 3
    m_max: float = math.pi / 3
    s_lower: Tuple[float, float] = (-0.5, -1.0)
    s_upper: Tuple[float, float] = (1.0, 1.0)
    length_ratio: float = 3.0
    noise: float = 0.02

    def __post_init__(self):
        if int(self.n_joints) != self.n_joints or self.n_joints < 1:
            raise ValueError(f"PlanarArm.n_joints={self.n_joints!r} must be an integer >= 1")
        if not 0 < self.m_max <= math.pi:
            raise ValueError(f"PlanarArm.m_max={self.m_max!r} must be in (0, pi] rad")
        if not self.length_ratio > 0:
            raise ValueError(f"PlanarArm.length_ratio={self.length_ratio!r} must be > 0")
        if not self.noise >= 0:
            raise ValueError(f"PlanarArm.noise={self.noise!r} must be >= 0")
        lo, hi = np.asarray(self.s_lower, float), np.asarray(self.s_upper, float)
        if lo.shape != (2,) or hi.shape != (2,) or not np.all(lo < hi):
            raise ValueError(f"PlanarArm needs a 2-D outcome box s_lower < s_upper; got {self.s_lower}, {self.s_upper}")

    @property
    def m_dim(self) -> int:
        return self.n_joints

    @property
    def s_dim(self) -> int:
        return 2

    @property
    def lengths(self) -> np.ndarray:
        return arm_lengths(self.n_joints, self.length_ratio)

    @property
    def m_lower(self) -> np.ndarray:
        return np.full(self.n_joints, -self.m_max, np.float32)

    @property
    def m_upper(self) -> np.ndarray:
        return np.full(self.n_joints, self.m_max, np.float32)

    @property
    def s_lower_array(self) -> np.ndarray:
        return np.asarray(self.s_lower, np.float32)

    @property
    def s_upper_array(self) -> np.ndarray:
        return np.asarray(self.s_upper, np.float32)

    def hand(self, m) -> jax.Array:
        """Noise-free hand position of command(s) m [..., n] (clipped into the joint limits)."""
        m = jnp.clip(m, self.m_lower, self.m_upper)
        return forward_kinematics(m, jnp.asarray(self.lengths, jnp.asarray(m).dtype))

    def execute(self, key, m) -> jax.Array:
        s = self.hand(m)
        s = s + self.noise * jax.random.normal(key, s.shape, s.dtype)
        return jnp.clip(s, self.s_lower_array, self.s_upper_array)

    @property
    def reach(self) -> float:
        """Radius of the disk the hand can reach at most (the arm's length, 1); exactly reachable when the joints
        can fold the arm (n·m_max ≥ π), an outer bound otherwise."""
        return 1.0

    def reachable(self, s) -> jax.Array:
        return jnp.sum(jnp.square(s), axis=-1) <= self.reach**2

    def sample_reachable(self, key, n: int) -> jax.Array:
        """n points uniform in the reachable disk (explauto's `testcases` for its high-dimensional arms)."""
        kr, ka = jax.random.split(key)
        r = self.reach * jnp.sqrt(jax.random.uniform(kr, (n,)))
        a = jax.random.uniform(ka, (n,), minval=-math.pi, maxval=math.pi)
        return jnp.stack([r * jnp.cos(a), r * jnp.sin(a)], -1)


ARM_PRESETS: Dict[str, Dict] = {
    # explauto/environment/simple_arm/__init__.py: make_arm_config(m_ndims, m_max, s_mins, s_maxs, ratio, noise)
    "low_dimensional": dict(n_joints=3, m_max=math.pi / 3, s_lower=(-0.5, -1.0), s_upper=(1.0, 1.0),
                            length_ratio=3.0, noise=0.02),
    "mid_dimensional": dict(n_joints=7, m_max=math.pi / 3, s_lower=(-0.5, -1.0), s_upper=(1.0, 1.0),
                            length_ratio=1.5, noise=0.02),
    "high_dimensional": dict(n_joints=50, m_max=math.pi / 12, s_lower=(-1.0, -1.0), s_upper=(1.0, 1.0),
                             length_ratio=1.0, noise=0.02),
    "high_dim_high_s_range": dict(n_joints=50, m_max=math.pi / 12, s_lower=(-2.0, -2.0), s_upper=(2.0, 2.0),
                                  length_ratio=1.0, noise=0.02),
    # A 15-joint arm whose goal box is 4× the reachable disk's bounding box (Baranes & Oudeyer 2013's experiment 1
    # used 15 DOF and a goal space larger than the reachable area; see the study's README for what was kept).
    "bo2013": dict(n_joints=15, m_max=math.pi / 3, s_lower=(-2.0, -2.0), s_upper=(2.0, 2.0),
                   length_ratio=1.0, noise=0.0),
}
ARM_PRESETS["default"] = ARM_PRESETS["low_dimensional"]


def make_arm(preset: str = "high_dim_high_s_range", **overrides) -> PlanarArm:
    """The arm of explauto configuration `preset` (or `bo2013`), with any field overridden."""
    if preset not in ARM_PRESETS:
        raise ValueError(f"unknown arm preset {preset!r}; valid: {', '.join(ARM_PRESETS)}")
    unknown = sorted(set(overrides) - {f.name for f in dataclasses.fields(PlanarArm)})
    if unknown:
        raise ValueError(f"unknown PlanarArm field(s) {unknown}; valid: {[f.name for f in dataclasses.fields(PlanarArm)]}")
    return PlanarArm(**{**ARM_PRESETS[preset], **overrides})


@dataclasses.dataclass(frozen=True, eq=False)
class WalkerOutcome:
    """The MJX walker's motor primitive as a goal-babbling environment: command m [24] in [−1, 1] (offsets,
    amplitudes, phases of the 8 servos' oscillators; `sra.envs.walker.WalkerPrimitives`), outcome s = (forward
    displacement d, heading change Δψ) of the torso over one primitive period from the rest posture, clipped
    into the goal box. Deterministic (reset_noise 0): the outcome is a function of m, as in the robot
    experiment. Expensive: one outcome is `period_substeps` MJX steps."""

    env: object = None
    """A `WalkerPrimitives` (default: its `paper` preset)."""

    def __post_init__(self):
        if self.env is None:
            from sra.envs.walker import WalkerPrimitives, WalkerPrimitivesConfig
            object.__setattr__(self, "env", WalkerPrimitives(WalkerPrimitivesConfig()))
        # Compiled, not eager: the walker's reset dispatched op by op takes ~10 s on a CPU, compiled ~2 s.
        object.__setattr__(self, "_rest", jax.jit(self.env.reset)(jax.random.PRNGKey(0)))

    @property
    def m_dim(self) -> int:
        return int(self.env.action_size)

    @property
    def s_dim(self) -> int:
        return 2

    @property
    def m_lower(self) -> np.ndarray:
        return -np.ones(self.m_dim, np.float32)

    @property
    def m_upper(self) -> np.ndarray:
        return np.ones(self.m_dim, np.float32)

    @property
    def s_lower_array(self) -> np.ndarray:
        return np.asarray(self.env.config.goal_lower, np.float32)

    @property
    def s_upper_array(self) -> np.ndarray:
        return np.asarray(self.env.config.goal_upper, np.float32)

    def outcome(self, m) -> jax.Array:
        """(d, Δψ) of one primitive period of command m [24] from rest (not clipped; (0, 0) if physics failed)."""
        state = self.env.step(self._rest, jnp.clip(m, -1.0, 1.0))
        return state.metrics["outcome"]

    def execute(self, key, m) -> jax.Array:
        return jnp.clip(self.outcome(m), self.s_lower_array, self.s_upper_array)

    def reachable(self, s) -> jax.Array:
        return self.env.reachable(s)

    def sample_reachable(self, key, n: int) -> jax.Array:
        """n points uniform in the estimated reachable ellipse."""
        kr, ka = jax.random.split(key)
        r = jnp.sqrt(jax.random.uniform(kr, (n,)))
        a = jax.random.uniform(ka, (n,), minval=-math.pi, maxval=math.pi)
        c = self.env.config
        return jnp.stack([c.reach_displacement * r * jnp.cos(a), c.reach_heading * r * jnp.sin(a)], -1)
