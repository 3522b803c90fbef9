"""Exploration strategies for goal babbling, each three pure functions over its own pytree state:

    state    = strategy.init(key)
    proposal = strategy.propose(key, state, memory)        # Proposal(m, goal, aimed, store, expected)
    state    = strategy.learn(state, memory, proposal, s)   # memory: before (m, s) is stored (the same as propose's)

One call of `propose` is one action: one command executed, one (m, s) pair stored. The strategies:

- `motor`: random motor babbling, m uniform in the (maturation-bounded) motor box.
- `goal`: random goal babbling, a goal uniform in the outcome box, m = the nearest-neighbour inverse model's
  command + N(0, σ²), σ = sigma_explo_ratio × the motor range (explauto's `random` interest model with its
  `nearest_neighbor` sensorimotor model). Until `bootstrap` pairs are stored, m is random (explauto: 2).
- `sagg`: goal babbling whose goals come from the SAGG-RIAC region tree (`sra.goals`, reused), fed the
  competence of each attempt (explauto's `tree` interest model plays this role; its selection rule differs:
  see the study's README).
- `mcsagg`: `sagg` under the maturational clock (McSAGG): ψ grows with competence progress and opens each
  joint's range proximal first (`sra.goals.maturation`).
- `sagg_riac`: the full algorithm of Baranes & Oudeyer (2010, 2013): a goal from the tree, then goal-directed
  low-level reaching, micro-action by micro-action, with a local linear inverse model (a Jacobian fitted on the
  nearest stored commands; Algorithm 1), an exploration phase when a micro-action lands farther than ε_max from
  where the model expected, and competence normalised by the start–goal distance (see `SaggRiacConfig`).
- `riac`: R-IAC in motor space for a forward model: commands from an R-IAC tree over the motor box, fed
  −(the nearest-neighbour forward model's prediction error) of each command before it is stored.

Any strategy but `sagg_riac` takes `maturation=True` (the `mc*` names): the clock bounds its commands and is fed
its learning signal (competence, or −prediction error for the motor-space ones).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, NamedTuple, Optional, Tuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from sra import goals as G
from sra.babbling.models import explore, local_linear, nn_forward, nn_inverse, pinv_step

COMPETENCES = ("exp", "normalized", "squared")


class Proposal(NamedTuple):
    m: jax.Array  # [Dm] the command to execute
    goal: jax.Array  # [Ds] the outcome aimed at (zeros when nothing is aimed at)
    aimed: jax.Array  # [] bool: goal is a self-generated goal of this action (for goal statistics)
    store: jax.Array = True  # [] bool: keep (m, s) in the memory (False: a return to a posture already stored)
    expected: Any = None  # [Ds] the outcome propose's model expects of m, for learn (sagg_riac's surprise test)


@dataclasses.dataclass(frozen=True)
class SaggRiacConfig:
    """The lower level of SAGG-RIAC (goal-directed reaching, Algorithm 1 of Baranes & Oudeyer 2010/2013)."""

    max_micro: int = 20
    """m_max: reaching micro-actions per goal before the attempt is given up."""
    step: float = 0.1
    """V: outcome-space length of each reaching sub-goal step (the arm's length is 1)."""
    max_dtheta: float = 0.2
    """Largest change of any joint in one micro-action (rad); the pseudo-inverse step is scaled down to it."""
    eps_max: float = 0.05
    """A micro-action landing farther than this from the model's prediction starts the exploration phase."""
    n_explore: int = 2
    """γ: random micro-actions (each out and back) of the exploration phase."""
    explore_dtheta: float = 0.05
    """σ of each joint's random micro-action in the exploration phase (rad)."""
    tolerance: float = 0.01
    """The goal counts as reached within this distance."""
    k: int = 0
    """Neighbours of the local linear fit (0: 2·Dm + 2)."""
    ridge: float = 1e-3
    """Ridge regularisation of the local Jacobian (and damping of its pseudo-inverse)."""
    return_to_rest: bool = True
    """Every attempt starts at the rest posture (its move back there is one action); False: where the last ended."""
    rest_frac: float = 0.25
    """The rest posture: every joint at rest_frac × its upper limit (a curled arm; 0, the stretched arm, is a
    singular posture whose Jacobian cannot move the hand along the arm)."""

    def __post_init__(self):
        for name in ("max_micro",):
            if getattr(self, name) < 1:
                raise ValueError(f"SaggRiacConfig.{name}={getattr(self, name)!r} must be >= 1")
        for name in ("step", "max_dtheta", "tolerance"):
            if not getattr(self, name) > 0:
                raise ValueError(f"SaggRiacConfig.{name}={getattr(self, name)!r} must be > 0")
        for name in ("eps_max", "explore_dtheta", "ridge", "n_explore", "k"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"SaggRiacConfig.{name}={getattr(self, name)!r} must be >= 0")


@dataclasses.dataclass(frozen=True)
class StrategyConfig:
    """Static settings shared by the strategies (a frozen dataclass: a change recompiles)."""

    sigma_explo_ratio: float = 0.1
    """Exploration noise of goal babbling's inverse model, × the motor range (explauto's default 0.1)."""
    bootstrap: int = 2
    """Random commands before the inverse model is used (explauto: until two distinct outcomes, i.e. 2)."""
    competence: str = "exp"
    """Competence fed to the goal tree by the one-action strategies: 'exp' = exp(−min(|g − s|, 10)) (explauto's
    tree), 'normalized' = −|g − s| / |start − g| (start: the outcome of the rest command) or 'squared'."""
    tree: G.SaggConfig = G.SaggConfig(dim=2, max_leaves=64, g_max=100, zeta=50)
    """The goal (or, for `riac`, motor) region tree; its dim is set from the space it covers."""
    tree_params: Tuple[float, float, float, float] = (0.7, 0.2, 0.1, 0.1)
    """SaggParams (p_mode1, p_mode2, p_mode3, sigma_frac)."""
    maturation_rates: Optional[Tuple[float, ...]] = None
    """k_i per motor dimension (strictly decreasing, proximal first); None: 3 → 1 evenly over the joints."""
    maturation_groups: Optional[Tuple[int, ...]] = None
    """Which rate each motor dimension uses (e.g. the walker's (0, 1) × 12 for hips/knees); None: one each."""
    psi0: float = 0.1
    """ψ at the start (McSAGG's clock; `sra.goals.maturation`)."""
    lam: float = 1.0
    """λ: ψ grows by min(maxinc, λ·CP) after an action whose competence progress CP is positive."""
    maxinc: float = 2e-4
    """Largest growth of ψ per action: full maturity after ≥ (1 − psi0)/maxinc = 4,500 actions of progress (the
    PPO loop's 0.01 is per update of many attempts; per action it would mature the arm in 90 actions)."""
    maturation_window: int = 20
    """Competences over which CP is measured."""
    sagg_riac: SaggRiacConfig = SaggRiacConfig()

    def __post_init__(self):
        if self.competence not in COMPETENCES:
            raise ValueError(f"StrategyConfig.competence={self.competence!r} is unknown; valid: {COMPETENCES}")
        if not self.sigma_explo_ratio >= 0:
            raise ValueError(f"StrategyConfig.sigma_explo_ratio={self.sigma_explo_ratio!r} must be >= 0")
        if self.bootstrap < 1:
            raise ValueError(f"StrategyConfig.bootstrap={self.bootstrap!r} must be >= 1")


class Strategy(NamedTuple):
    name: str
    init: Callable[[jax.Array], Any]
    propose: Callable[..., Proposal]
    learn: Callable[..., Any]
    stats: Callable[[Any], dict]


def _competence(kind, goal, s, start):
    if kind == "exp":
        return jnp.exp(-jnp.minimum(jnp.linalg.norm(goal - s, axis=-1), 10.0))
    return G.competence(goal, s, start, kind)


# ------------------------------------------------------------------------------------------------ maturation


def _maturation(env, cfg: StrategyConfig):
    """(params, centre [Dm], half [Dm], groups [Dm]) of the maturational clock over env's motor box."""
    lo, hi = np.asarray(env.m_lower, np.float32), np.asarray(env.m_upper, np.float32)
    groups = np.arange(lo.shape[0]) if cfg.maturation_groups is None else np.asarray(cfg.maturation_groups)
    if groups.shape != lo.shape:
        raise ValueError(f"maturation_groups has {groups.shape[0]} entries; the motor space has {lo.shape[0]} dims")
    n_rates = int(groups.max()) + 1
    rates = (np.linspace(3.0, 1.0, n_rates) if n_rates > 1 else np.ones(1)) if cfg.maturation_rates is None \
        else np.asarray(cfg.maturation_rates, np.float32)
    if rates.shape != (n_rates,):
        raise ValueError(f"maturation_rates needs {n_rates} rates (one per group); got {rates.shape[0]}")
    params = G.MaturationParams(rates=jnp.asarray(rates, jnp.float32), psi0=cfg.psi0, lam=cfg.lam,
                                maxinc=cfg.maxinc)
    return params, jnp.asarray((lo + hi) / 2), jnp.asarray((hi - lo) / 2), jnp.asarray(groups)


def _motor_bounds(env, mat, clock):
    """The command box: the env's, or centre ± r_i(ψ)·half under the clock."""
    lo, hi = jnp.asarray(env.m_lower), jnp.asarray(env.m_upper)
    if clock is None:
        return lo, hi
    params, centre, half, groups = mat
    r = G.joint_ranges(clock.psi, params.rates, params.r_min)[groups]
    return centre - r * half, centre + r * half


# ------------------------------------------------------------------------------------------------ one-action strategies


@struct.dataclass
class BabbleState:
    tree: Any  # SaggState or None
    clock: Any  # MaturationState or None
    start: jax.Array  # [Ds] outcome of the rest command (the 'normalized' competence's start)


def make_strategy(name: str, env, config: StrategyConfig = StrategyConfig()) -> Strategy:
    """The strategy `name` (see `STRATEGIES`) over `env`'s boxes."""
    if name not in STRATEGIES:
        raise ValueError(f"unknown babbling strategy {name!r}; valid: {', '.join(STRATEGIES)}")
    if name == "sagg_riac":
        return _sagg_riac(env, config)
    base = name[2:] if name.startswith("mc") else name
    matured = name.startswith("mc")
    m_lo, m_hi = jnp.asarray(env.m_lower), jnp.asarray(env.m_upper)
    s_lo, s_hi = jnp.asarray(env.s_lower_array), jnp.asarray(env.s_upper_array)
    sigma = config.sigma_explo_ratio * (m_hi - m_lo)
    mat = _maturation(env, config) if matured else None
    tparams = G.SaggParams(*config.tree_params)
    if base in ("sagg", "riac"):
        mode, lo, hi = ("sagg", s_lo, s_hi) if base == "sagg" else ("riac", m_lo, m_hi)
        tree_cfg = dataclasses.replace(config.tree, dim=int(lo.shape[0]), mode=mode)
    rest_m = (m_lo + m_hi) / 2

    def init(key):
        tree = G.init(tree_cfg, lo, hi) if base in ("sagg", "riac") else None
        clock = G.maturation_init(mat[0], config.maturation_window) if matured else None
        return BabbleState(tree=tree, clock=clock, start=env.hand(rest_m) if hasattr(env, "hand") else
                           jnp.zeros_like(s_lo))

    def propose(key, state, mem):
        k_goal, k_m, k_noise = jax.random.split(key, 3)
        b_lo, b_hi = _motor_bounds(env, mat, state.clock)
        random_m = jax.random.uniform(k_m, m_lo.shape, minval=b_lo, maxval=b_hi)
        if base == "motor":
            return Proposal(random_m, jnp.zeros_like(s_lo), jnp.bool_(False))
        if base == "riac":
            m = jnp.clip(G.sample(k_goal, state.tree, 1, tparams)[0], b_lo, b_hi)
            return Proposal(m, jnp.zeros_like(s_lo), jnp.bool_(False))
        if base == "goal":
            goal = jax.random.uniform(k_goal, s_lo.shape, minval=s_lo, maxval=s_hi)
        else:  # sagg
            goal = G.sample(k_goal, state.tree, 1, tparams)[0]
        m = explore(k_noise, nn_inverse(mem, goal), sigma, b_lo, b_hi)
        return Proposal(jnp.where(mem.n >= config.bootstrap, m, random_m), goal, jnp.bool_(True))

    def learn(state, mem, prop, s):
        if base in ("motor", "riac"):
            # −prediction error of the forward model before this pair is stored (0 on an empty memory)
            signal = -jnp.where(mem.n > 0, jnp.linalg.norm(nn_forward(mem, prop.m) - s), 0.0)
        else:
            signal = _competence(config.competence, prop.goal, s, state.start)
        tree, clock = state.tree, state.clock
        if base == "sagg":
            tree = G.update(tree, prop.goal[None], signal[None])
        elif base == "riac":
            tree = G.update(tree, prop.m[None], signal[None])
        if matured:
            clock = G.maturation_update(clock, signal[None], mat[0], valid=(mem.n > 0)[None])
        return state.replace(tree=tree, clock=clock)

    def stats(state):
        out = {}
        if state.tree is not None:
            t = G.stats(state.tree)
            out.update(n_leaves=t["n_leaves"], capacity_hits=t["capacity_hits"])
        if state.clock is not None:
            out["psi"] = state.clock.psi
        return out

    return Strategy(name, init, propose, learn, stats)


# ------------------------------------------------------------------------------------------------ full SAGG-RIAC


@struct.dataclass
class ReachState:
    tree: Any  # SaggState over the outcome box
    goal: jax.Array  # [Ds] the current attempt's goal
    start: jax.Array  # [Ds] where the attempt started (outcome)
    theta: jax.Array  # [Dm] the current posture
    x: jax.Array  # [Ds] its observed outcome
    micro: jax.Array  # [] int32 reaching micro-actions so far in this attempt
    explore_left: jax.Array  # [] int32 actions left in the exploration phase (odd: move back, even: move out)
    fresh: jax.Array  # [] bool: the next action starts a new attempt
    attempts: jax.Array  # [] int32 attempts finished
    reached: jax.Array  # [] int32 attempts that reached their goal
    explorations: jax.Array  # [] int32 exploration phases started


def _sagg_riac(env, config: StrategyConfig) -> Strategy:
    rc = config.sagg_riac
    m_lo, m_hi = jnp.asarray(env.m_lower), jnp.asarray(env.m_upper)
    s_lo, s_hi = jnp.asarray(env.s_lower_array), jnp.asarray(env.s_upper_array)
    dm = int(m_lo.shape[0])
    k = rc.k or min(2 * dm + 2, 4096)
    tree_cfg = dataclasses.replace(config.tree, dim=int(s_lo.shape[0]), mode="sagg")
    tparams = G.SaggParams(*config.tree_params)
    rest = (m_lo + m_hi) / 2 + rc.rest_frac * (m_hi - m_lo) / 2
    rest_x = env.hand(rest) if hasattr(env, "hand") else jnp.zeros_like(s_lo)
    to_rest = jnp.bool_(rc.return_to_rest)

    def init(key):
        z = jnp.zeros((), jnp.int32)
        return ReachState(tree=G.init(tree_cfg, s_lo, s_hi), goal=jnp.zeros_like(s_lo), start=rest_x, theta=rest,
                          x=rest_x, micro=z, explore_left=z, fresh=jnp.bool_(True), attempts=z, reached=z,
                          explorations=z)

    def propose(key, st, mem):
        k_goal, k_rnd = jax.random.split(key)
        new_goal = G.sample(k_goal, st.tree, 1, tparams)[0]  # a new attempt's goal, used when st.fresh
        goal = jnp.where(st.fresh, new_goal, st.goal)
        back_to_rest = st.fresh & to_rest
        # reaching micro-action from (theta, x) towards goal with the local linear inverse model
        lin = local_linear(mem, st.theta, min(k, mem.capacity), ridge=rc.ridge)
        dx = goal - st.x
        dist = jnp.linalg.norm(dx)
        dx = dx * jnp.minimum(1.0, rc.step / jnp.maximum(dist, 1e-12))
        dtheta = pinv_step(lin.jacobian, dx, rc.ridge)
        dtheta = dtheta * jnp.minimum(1.0, rc.max_dtheta / jnp.maximum(jnp.max(jnp.abs(dtheta)), 1e-12))
        reach_m = jnp.clip(st.theta + dtheta, m_lo, m_hi)
        # exploration phase: odd counts move back to theta, even counts try a random micro-action around it
        rnd = jnp.clip(st.theta + rc.explore_dtheta * jax.random.normal(k_rnd, st.theta.shape), m_lo, m_hi)
        explore_m = jnp.where(st.explore_left % 2 == 1, st.theta, rnd)
        m = jnp.where(back_to_rest, rest, jnp.where(st.explore_left > 0, explore_m, reach_m))
        # before two pairs exist there is nothing to fit: random commands (as the one-action strategies)
        booting = mem.n < config.bootstrap
        m = jnp.where(booting, jax.random.uniform(k_rnd, m_lo.shape, minval=m_lo, maxval=m_hi), m)
        # the outcome the local model expects of m, for learn's surprise test: learn sees the same memory (the
        # pair is stored after it) and posture, so this fit is the one it would make (one fit per action)
        expected = lin.offset + lin.jacobian @ (m - st.theta)
        # Returns to a posture already visited (rest after the first attempt, the exploration phase's moves back)
        # cost an action but are not stored again: in a noise-free arm they would be exact duplicates, which
        # crowd out the distinct neighbours the local Jacobian is fitted on (k copies of rest: J = 0, no move).
        returning = (back_to_rest & (st.attempts > 0)) | (~st.fresh & (st.explore_left > 0) & (st.explore_left % 2 == 1))
        return Proposal(m, goal, st.fresh, booting | ~returning, expected)

    def learn(st, mem, prop, s):
        goal = prop.goal
        starting = st.fresh
        bootstrapping = mem.n < config.bootstrap
        # --- where the attempt stands after this action
        moved_to_rest = starting & to_rest & ~bootstrapping
        exploring = (st.explore_left > 0) & ~starting
        reaching = ~bootstrapping & ((~starting & ~exploring) | (starting & ~to_rest))
        # expected outcome of a reaching move under the local model fitted in propose (on this same memory)
        surprised = reaching & (rc.n_explore > 0) & (jnp.linalg.norm(s - prop.expected) > rc.eps_max)
        start = jnp.where(starting, jnp.where(moved_to_rest, s, st.x), st.start)
        # the posture after this action: reaching moves are kept unless they surprised (then: move back first)
        theta = jnp.where(moved_to_rest, prop.m, jnp.where(reaching & ~surprised, prop.m, st.theta))
        x = jnp.where(moved_to_rest, s, jnp.where(reaching & ~surprised, s, st.x))
        theta = jnp.where(bootstrapping, prop.m, theta)
        x = jnp.where(bootstrapping, s, x)
        explore_left = jnp.where(surprised, 2 * rc.n_explore + 1, jnp.maximum(st.explore_left - exploring, 0))
        micro = jnp.where(starting, 0, st.micro) + reaching
        # --- does the attempt end?
        miss = jnp.linalg.norm(goal - jnp.where(reaching & surprised, s, x))
        done = ~bootstrapping & ~moved_to_rest & (explore_left == 0) & \
            ((miss <= rc.tolerance) | (micro >= rc.max_micro))
        final = jnp.where(reaching & surprised, s, x)
        comp = G.competence(goal, final, start, "normalized")
        tree = jax.lax.cond(done, lambda t: G.update(t, goal[None], comp[None]), lambda t: t, st.tree)
        return st.replace(tree=tree, goal=goal, start=start, theta=theta, x=x, micro=micro,
                          explore_left=explore_left, fresh=done | (st.fresh & bootstrapping),
                          attempts=st.attempts + done, reached=st.reached + (done & (miss <= rc.tolerance)),
                          explorations=st.explorations + surprised)

    def stats(st):
        t = G.stats(st.tree)
        return {"n_leaves": t["n_leaves"], "capacity_hits": t["capacity_hits"], "attempts": st.attempts,
                "reached": st.reached, "explorations": st.explorations}

    return Strategy("sagg_riac", init, propose, learn, stats)


STRATEGIES = ("motor", "goal", "sagg", "mcsagg", "sagg_riac", "riac", "mcmotor", "mcriac")
"""Strategy names; `mc*` = under the maturational clock."""
