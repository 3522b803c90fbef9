"""Curricula: what changes an env's inputs over training, as plug-ins the training loop composes.

A curriculum is an object of pure functions (its state lives in `TrainState.curricula[name]`):

    init(hyper, key, env_state)                     -> (state, key, env_state)   once, at the learner's birth
    start_rollout(state, key, hyper)                -> (plan, xs, key)           before each rollout
    before_step(state, plan, x, env_state, ctx, hyper) -> {loop input: [num_envs, ...]}   before every decision
    record(env_state)                               -> {name: [num_envs, ...]}  after every decision (into traj)
    after_rollout(state, traj, plan, ctx, hyper)    -> (state, {metric: scalar})         once per update
    inputs_at(state, env_state, train_state, hyper) -> {loop input: [num_envs, ...]}   for a rollout after training

`xs` (or None) is scanned over the rollout's decisions (`x` its row); `ctx` holds the learner's counters
(`steps`, `episodes`: before the decision in `before_step`, after the rollout in `after_rollout`); what
`before_step` returns is written into the env's `info["loop"]` (which `AutoReset` keeps), and `traj` holds, per
decision, what `before_step` wrote (`traj["written"]`) and what `record` returned (`traj["record"]`).
`inputs_at` is what a trained learner's rollout (sra.agent) writes before every decision: the curriculum's inputs
as they stood at the end of training (`train_state`: the learner's `TrainState`, with its counters). A curriculum
whose learners may be evaluated on fixed goals has `evaluator(act, wrap_env)` (see `GoalCurriculum`), and
`action_ranges = True` where it writes the `joint_range` input the `ActionRange` wrapper applies.
`curricula_for(config, env)` builds the ones that apply: `PenaltyOnset` where the env takes a `penalty_coef`,
`GoalCurriculum` (goal sampler + optional maturational clock) where `config.goals` names a sampler.

A curriculum also owns its face on the command line (static functions; `sra.cli` names none of them):
`add_flags(group)` adds its `train.py` flags, `from_flags(args)` says what they set (static Config fields, the base
learner's traced fields, sweep axes), `describe(hyper)` its words in the printed settings, `summary(metrics, ...)`
its lines at the end of a run, and `examples` / `integer_fields` feed `--help` and `--grid`.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Dict, NamedTuple, Optional, Tuple

import jax
import jax.numpy as jnp
import numpy as np

from sra import goals as G
from sra.config import Config, Hyper, fmt_steps, register_params
from sra.envs.base import ATTEMPT_METRICS, LOOP, loop_inputs_of
from sra.errors import UsageError, parse_float_list, step_count


def last_decision_step(config: Config) -> int:
    """The learner step count at the run's last decision (before it)."""
    return config.num_updates * config.buffer_size - config.num_envs


def penalty_coefficients(current: jax.Array, starting: jax.Array, steps, episodes, params) -> jax.Array:
    """[num_envs] movement-penalty coefficients for the next decision (the curriculum's lesson 2), from each env's
    `current` coefficient, whether it is at an episode's first decision (`starting`), the learner's step count and
    its finished episodes; `params`: the curriculum's parameters (`hyper.curricula["penalty"]`) or a whole `Hyper`.

    onset_gating = 0: every env has `penalty` from learner step `onset` on. 1: as ML-Agents 0.17
    applied its curriculum: the lesson changes only once `min_lesson_length` episodes have finished (and the
    onset is reached), and each env reads the new value at its next episode start (`OnEpisodeBegin` ->
    `SetResetParameters` in the original). ML-Agents 0.17 forced that start at once (its trainer controller resets
    every env on a lesson change: `reset_env_if_ready` -> `end_trainer_episodes`); with all envs' episodes aligned,
    as here, the two coincide whenever the change falls on an episode boundary (any onset that is a multiple of
    num_envs x episode length, e.g. all the paper's)."""
    p = params.curricula["penalty"] if isinstance(params, Hyper) else params
    on = steps >= p["onset"]
    gated = p["onset_gating"] > 0.5
    on = on & (~gated | (episodes >= p["min_lesson_length"]))
    target = jnp.broadcast_to(jnp.where(on, p["penalty"], 0.0).astype(jnp.float32), current.shape)
    return jnp.where(gated & ~starting, current, target)


class Curriculum:
    """What a registered curriculum does where it says nothing else: no state, no plan, no record, no inputs after
    training, no joint ranges; every field it reads matters as it is; subclasses set `name`, `metrics`, `params`,
    `applies` and the functions they need (`register_curriculum` lists them all)."""

    name = ""
    metrics: Tuple[str, ...] = ()
    params: Dict[str, Tuple[float, str]] = {}
    """Its traced parameters: {name: (default, what it does)}, carried by every learner under
    `Hyper.curricula[self.name]` (`register_curriculum` declares them to `sra.config`)."""
    fields: Tuple[str, ...] = ()
    """The traced parameters it reads: its `params` (`register_curriculum` sets it)."""
    columns: Tuple[str, ...] = ()
    names: Dict[str, Callable] = {}
    action_ranges = False

    integer_fields: Tuple[str, ...] = ()
    """Fields whose sweep values (`--grid FIELD=...`) are whole numbers (rounded when parsed)."""
    examples: Tuple[str, ...] = ()
    """`train.py` command lines for `--help` ("command   # what it does")."""

    def __init__(self, config: Config = None, env=None, num_envs: int = 0, after_reset: Callable = None):
        pass

    # ------------------------------------------------------------------ its face on the command line
    @staticmethod
    def add_flags(group) -> None:
        """Add its `train.py` flags to `group` (an argparse group of its own). A flag that a study's run may leave
        alone defaults to None."""

    @staticmethod
    def from_flags(args) -> Dict[str, Dict[str, Any]]:
        """What its flags (the parsed `args`) set: {"config": static Config fields, "hyper": the base learner's
        traced fields the flags gave, "defaults": traced fields a command-line run starts from unless its study or
        a flag says otherwise, "grid": sweep axes {field: values}}; a ValueError naming the value where one is not
        valid. Every part may be left out."""
        return {}

    @staticmethod
    def describe(hyper) -> str:
        """A few words on its traced values in the printed settings (`hyper`: the learners' Hyper on the host),
        after its name; "" for none."""
        return ""

    @staticmethod
    def summary(metrics: Dict[str, np.ndarray], first_last: Callable) -> Tuple[str, ...]:
        """Lines for the end of a run from its metrics ({name: [learners, updates]}); `first_last(x)` gives the
        means over the first and the last tenth of the updates."""
        return ()

    @staticmethod
    def applies(config: Config, env) -> bool:
        raise NotImplementedError

    @staticmethod
    def effective(values: Dict[str, float], config: Config) -> Dict[str, Any]:
        return dict(values)

    @staticmethod
    def why_same(raw: Dict[str, list], config: Config) -> Optional[str]:
        return None

    def init(self, hyper: Hyper, key, env_state):
        return None, key, env_state

    def start_rollout(self, state, key, hyper: Hyper):
        return None, None, key

    def record(self, env_state) -> Dict[str, jax.Array]:
        return {}

    def inputs_at(self, state, env_state, train_state, hyper: Hyper) -> Dict[str, jax.Array]:
        return {}


class PenaltyOnset(Curriculum):
    """The critical-period curriculum: lesson 1 without, lesson 2 with the movement penalty (`hyper.onset`,
    `hyper.penalty`, `hyper.onset_gating`). Metrics: `penalty_coef` (the mean coefficient at the rollout's end) and
    `lesson` (1 + the share of envs in lesson 2)."""

    name = "penalty"
    metrics = ("penalty_coef", "lesson")
    params = {
        "onset": (0.0, "Learner step at which lesson 2 (the movement penalty) starts."),
        "penalty": (0.001, "Movement-penalty coefficient in lesson 2."),
        "onset_gating": (0.0, "1: the onset as ML-Agents 0.17 applied its curriculum (`measure: progress`, "
                              "`min_lesson_length`): lesson 2 starts only once `min_lesson_length` episodes have "
                              "finished, and each env picks the penalty up at its next episode start. 0: every env "
                              "from the exact learner step `onset` on."),
        "min_lesson_length": (100.0, "Finished episodes (of all the learner's envs) before a lesson can change "
                                     "[code: Reacher.yaml 100]."),
    }
    columns = ("onset", "penalty")
    """The fields every learner table (`Learners.table`, metrics.npz) holds, whether or not a run varies them."""
    names = {"onset": lambda v: f"onset {fmt_steps(v)}"}
    """How a condition's name shows a field's value (else `field=value`)."""
    integer_fields = ("onset",)
    examples = ("train.py --preset mlagents --steps 6e6 --seeds 5 --onset 4e5   # the paper's learner and budget",
                "train.py --onsets 0,4e5,8e5,2e6 --seeds 3   # four onsets x 3 seeds, one program")

    @staticmethod
    def add_flags(group) -> None:
        group.add_argument("--onset", type=step_count, default=None, help="learner step at which the movement "
                           "penalty starts (lesson 2); default: the study's, else 400K, the paper's best condition")
        group.add_argument("--onsets", default=None, help="sweeps: onsets as a list '0,4e5,8e5,2e6' or a range "
                           "'START:STOP:STEP' (STOP excluded), e.g. 0:3000000:100000 (= --grid onset=...)")
        group.add_argument("--penalty", type=float, default=None, help="movement-penalty coefficient in lesson 2 "
                           "(default: the study's, else 1e-3)")
        group.add_argument("--onset-gating", action="store_true", help="the onset as ML-Agents 0.17 applied it: "
                           "the lesson changes only after 100 finished episodes, and each env takes the penalty at "
                           "its next episode start")

    @staticmethod
    def from_flags(args) -> Dict[str, Dict[str, Any]]:
        hyper = {} if args.onset is None else {"onset": float(args.onset)}
        if args.onset_gating:
            hyper["onset_gating"] = 1.0
        if args.penalty is not None:
            if not (np.isfinite(args.penalty) and args.penalty >= 0):
                raise UsageError(f"--penalty must be a finite number >= 0, got {args.penalty!r}")
            hyper["penalty"] = float(args.penalty)
        grid = {"onset": parse_float_list(args.onsets, "--onsets", integer=True)} if args.onsets else {}
        return {"defaults": {"onset": 400_000.0}, "hyper": hyper, "grid": grid}

    @staticmethod
    def describe(hyper) -> str:
        onsets = [fmt_steps(v) for v in np.unique(np.asarray(hyper.onset))]
        penalties = [f"{v:g}" for v in np.unique(np.asarray(hyper.penalty, np.float64))]
        one = lambda vals: vals[0] if len(vals) == 1 else "{" + ", ".join(vals) + "}"  # noqa: E731
        return f"(movement penalty {one(penalties)} from learner step {one(onsets)})"

    @staticmethod
    def applies(config: Config, env) -> bool:
        return "penalty_coef" in loop_inputs_of(env)

    @staticmethod
    def effective(values: Dict[str, float], config: Config) -> Dict[str, Any]:
        """What the program does with these values of `fields` under `config`'s budget: conditions with equal
        effective values (and equal other traced values) run the same program."""
        if values["penalty"] == 0:
            return {"penalty": 0.0}
        if values["onset"] > last_decision_step(config):
            return {"onset": "never"}
        # The penalty starts at the first decision whose learner step reaches the onset.
        return dict(values, onset=math.ceil(values["onset"] / config.num_envs))

    @staticmethod
    def why_inactive(config: Config) -> str:
        return f"env {config.env!r} has no movement-penalty curriculum, so onset and penalty change nothing"

    @staticmethod
    def why_same(raw: Dict[str, list], config: Config) -> Optional[str]:
        """Why conditions whose `fields` take the values `raw` ({field: sorted distinct values}) coincide."""
        last = last_decision_step(config)
        onsets = ", ".join(fmt_steps(v) for v in raw["onset"])
        if raw["penalty"] == [0.0]:
            return "their penalty is 0, so the onset changes nothing"
        if min(raw["onset"]) > last:
            return (f"onsets {onsets} fall after the run's last decision (learner step {last:,}), so the penalty "
                    f"never starts; a budget of more than {max(raw['onset']):,.0f} learner steps (--steps) "
                    "separates them")
        if len(raw["onset"]) > 1:
            return (f"onsets {onsets} start the penalty at the same decision (the step count grows by "
                    f"{config.num_envs} envs per decision)")
        return None

    def before_step(self, state, plan, x, env_state, ctx, hyper: Hyper) -> Dict[str, jax.Array]:
        starting = env_state.info["episode"]["length"] == 0  # EpisodeStats: no decision taken in this episode
        current = env_state.info[LOOP]["penalty_coef"]
        return {"penalty_coef": penalty_coefficients(current, starting, ctx["steps"], ctx["episodes"],
                                                     hyper.curricula[self.name])}

    def inputs_at(self, state, env_state, train_state, hyper: Hyper) -> Dict[str, jax.Array]:
        # Every env at an episode start, so the gated lesson is read as a new episode would read it.
        current = env_state.info[LOOP]["penalty_coef"]
        return {"penalty_coef": penalty_coefficients(current, jnp.ones(current.shape, bool), train_state.learner_steps,
                                                     train_state.episodes, hyper.curricula[self.name])}

    def after_rollout(self, state, traj, plan, ctx, hyper: Hyper):
        # With the ML-Agents gating the lesson is per env: the share whose last decision carried the penalty.
        p = hyper.curricula[self.name]
        gated_share = (traj["written"]["penalty_coef"][-1] > 0).mean()
        lesson = jnp.where((p["onset_gating"] > 0.5) & (p["penalty"] > 0), gated_share,
                           (ctx["steps"] >= p["onset"]).astype(jnp.float32))
        return state, {"penalty_coef": lesson * p["penalty"], "lesson": lesson + 1.0}


class GoalState(NamedTuple):
    sampler: Any      # the sampler's state (a tuple over Config.switch_samplers with goals='switch')
    maturation: Any   # G.MaturationState with config.maturation, else None


def group_rates(proximal, distal, groups: int) -> jax.Array:
    """[groups] opening rates k_0 > ... > k_{J-1}: evenly spaced from the proximal group's rate to the distal
    group's (J = 2: exactly the two; J = 1: the proximal rate alone)."""
    if groups < 1:
        raise ValueError(f"the maturational clock needs >= 1 joint group, got {groups!r}")
    if groups <= 2:
        return jnp.stack([proximal, distal][:groups], -1)
    frac = jnp.arange(1, groups - 1, dtype=jnp.float32) / (groups - 1)
    proximal, distal = jnp.asarray(proximal, jnp.float32), jnp.asarray(distal, jnp.float32)
    middle = proximal[..., None] + (distal - proximal)[..., None] * frac
    return jnp.concatenate([proximal[..., None], middle, distal[..., None]], -1)


def maturation_params(hyper: Hyper, groups: int = 2) -> G.MaturationParams:
    p = hyper.curricula["goals"]
    rates = group_rates(p["mat_rate_proximal"], p["mat_rate_distal"], groups)
    return G.MaturationParams(rates=rates, r_min=p["mat_r_min"], psi0=p["mat_psi0"], lam=p["mat_lam"],
                              maxinc=p["mat_maxinc"])


def joint_range(mat: G.MaturationState, hyper: Hyper, groups: int = 2) -> jax.Array:
    """[groups] command ranges (proximal first) at the clock's ψ; full where the learner's `maturation` is 0."""
    p = maturation_params(hyper, groups)
    r = G.joint_ranges(mat.psi, p.rates, p.r_min)
    return jnp.where(hyper.curricula["goals"]["maturation"] > 0.5, r, jnp.ones_like(r))


def range_metric_names(groups: int) -> Tuple[str, ...]:
    """The clock's per-group range metrics: `range_proximal` (group 0), `range_group1` ... and `range_distal` (the
    last group; absent with one group)."""
    middle = tuple(f"range_group{j}" for j in range(1, groups - 1))
    return ("range_proximal",) + middle + (("range_distal",) if groups > 1 else ())


def joint_groups(env) -> int:
    """How many joint groups an env's `action_joints` names (the maturational clock opens one range per group)."""
    joints = tuple(getattr(getattr(env, "unwrapped", env), "action_joints", ()) or ())
    return max(int(j) for j in joints) + 1 if joints else 0


class GoalCurriculum(Curriculum):
    """Goals from a sampler (sra.goals) for a goal task (sra.envs.base.GoalTask), and McSAGG's maturational clock.

    The sampler's tree is fixed during a rollout, so `start_rollout` draws the rollout's goals in one call, one per
    env and decision ([rollout_length, num_envs, D], the same distribution as a draw before every step), and
    `before_step` writes the step's row into `goal_pending` (the env starts each new attempt there). After the
    rollout the finished attempts' (goal, competence) pairs, in time order, are compacted into a fixed buffer of
    num_envs x goals_per_episode x (⌈rollout_length / episode_length⌉ + 1) entries with a validity mask (overflow is
    counted in `attempts_dropped`) and fed to the sampler's masked `update`. `goals='switch'` holds the three
    samplers of `config.switch_samplers`; each learner draws from the one its traced `hyper.goal_sampler` names, and every
    learner's outcomes also go into its own SAGG tree (for a uniform or fixed learner an observer).

    With `config.maturation` the clock's ranges r_i(ψ) (`joint_range`, proximal rate > distal rate) are written
    into `joint_range` before every step (the `ActionRange` wrapper applies them) and ψ grows with the finished
    attempts' competence progress (`G.maturation_update`); `hyper.maturation` = 0 keeps the ranges full while the
    clock still runs."""

    name = "goals"
    params = {
        "goal_sampler": (0.0, "goals='switch' only: which sampler this learner uses, an index into "
                              "`Config.switch_samplers` (by default 0 sagg, 1 uniform, 2 fixed)."),
        "maturation": (1.0, "With Config.maturation, 1: the clock limits this learner's joint ranges; 0: the clock "
                            "runs but every joint keeps its full range (so McSAGG and SAGG learners share one "
                            "program)."),
        "mat_psi0": (0.1, "The maturational clock's psi at birth."),
        "mat_lam": (1.0, "lambda: psi grows by min(maxinc, lambda x competence progress) per update while the "
                         "progress is > 0."),
        "mat_maxinc": (0.01, "Largest growth of psi per update."),
        "mat_rate_proximal": (2.0, "Proximo-distal opening rates: r_j(psi) = clip(k_j psi, r_min, 1), k_proximal "
                                   "> k_distal (the arm's shoulder and elbow, the walker's hips and knees); an env "
                                   "with J > 2 joint groups gets J rates evenly spaced from k_proximal (group 0) "
                                   "to k_distal (group J - 1)."),
        "mat_rate_distal": (1.0, "See mat_rate_proximal."),
        "mat_r_min": (0.0, "Smallest command range of any joint (fraction of the full range)."),
        **G.all_params(),  # and every registered sampler's own (the region trees': goal_p_mode1..3, goal_sigma)
    }
    metrics = ("goal_reachable_frac", "attempt_reachable_frac", "competence", "attempts", "attempts_dropped",
               "goal_leaves", "goal_splits", "goal_capacity_hits", "goal_points")
    maturation_metrics = ("psi", "competence_progress")
    """Plus one range per joint group (`range_metric_names`: range_proximal ... range_distal)."""
    examples = ("train.py --env goal_reacher --goals sagg   # goal-conditioned arm, SAGG-RIAC goals",
                "train.py --env goal_reacher --goals sagg --maturation   # McSAGG: ranges open with progress")

    @staticmethod
    def add_flags(group) -> None:
        group.add_argument("--goals", default=None, help="goal sampler for goal-conditioned envs (e.g. --env "
                           f"goal_reacher), one of {' | '.join(G.sampler_names())} or switch. Built in: sagg and "
                           "riac grow region trees, uniform draws over the goal box, fixed cycles the task's fixed "
                           "targets, reachable is the oracle (uniform over the goals the body can reach); 'switch' "
                           "lets each learner's traced Hyper.goal_sampler pick one of Config.switch_samplers (the "
                           "sagg_reacher sweep uses it)")
        group.add_argument("--maturation", action="store_true", help="McSAGG's maturational clock: joint command "
                           "ranges open with competence progress, proximal before distal (needs --goals)")

    @staticmethod
    def from_flags(args) -> Dict[str, Dict[str, Any]]:
        config = {"goals": args.goals} if args.goals is not None else {}
        if args.maturation:
            config["maturation"] = True
        return {"config": config}

    @staticmethod
    def summary(metrics: Dict[str, np.ndarray], first_last: Callable) -> Tuple[str, ...]:
        if "goal_reachable_frac" not in metrics:
            return ()
        (fa, fb), (ca, cb) = first_last(metrics["goal_reachable_frac"]), first_last(metrics["competence"])
        return (f"goals within reach: first tenth {fa:.2f} -> last tenth {fb:.2f}; competence {ca:.2f} -> {cb:.2f}",)

    @staticmethod
    def applies(config: Config, env) -> bool:
        return config.goals != "none"

    @staticmethod
    def why_inactive(config: Config) -> str:
        return "the run has no goal sampler (goals='none'), so the goal and maturation fields change nothing"

    def __init__(self, config: Config, env, num_envs: int, after_reset: Callable):
        if not getattr(env, "goal_conditioned", False):
            raise ValueError(f"goals={config.goals!r} needs a goal-conditioned env (e.g. goal_reacher, "
                             f"walker_primitives); env {config.env!r} has no goals. Use goals='none' for it.")
        self.config, self.env, self.num_envs = config, env, num_envs
        self.after_reset = after_reset
        self.switch = config.goals == "switch"
        self.maturation = config.maturation
        tree = G.SaggConfig(dim=env.goal_dim, max_leaves=config.goal_max_leaves, g_max=config.goal_g_max,
                            zeta=config.goal_zeta, n_candidates=config.goal_candidates,
                            competence=env.competence_kind)
        kinds = config.switch_samplers if self.switch else (config.goals,)
        self.samplers = [G.make_sampler(k, env.goal_lower, env.goal_upper, env.fixed_targets(), tree,
                                        reachable=env.reachable) for k in kinds]
        length = env.fixed_episode_length or env.config.episode_length
        # At most goals_per_episode attempts per episode, and ⌈T / L⌉ + 1 episodes touch a rollout of T.
        self.capacity = num_envs * env.goals_per_episode * (math.ceil(config.rollout_length / length) + 1)
        self.groups = joint_groups(env)
        if self.maturation:
            if self.groups < 1:
                raise ValueError(f"maturation=True needs an env that declares `action_joints` (the joint group each "
                                 f"action dimension drives); env {config.env!r} declares none")
            self.metrics = self.metrics + self.maturation_metrics + range_metric_names(self.groups)

    # ------------------------------------------------------------------ the samplers behind one face
    def _init_samplers(self):
        return tuple(s.init() for s in self.samplers) if self.switch else self.samplers[0].init()

    def _params(self, hyper: Hyper):
        """Each sampler's own traced parameters, as its sample and update take them."""
        values = hyper.curricula[self.name]
        return [G.traced_params(s.kind, values) for s in self.samplers]

    def sample(self, key, sampler_state, n: int, hyper: Hyper) -> jax.Array:
        params = self._params(hyper)
        if not self.switch:
            return self.samplers[0].sample(key, sampler_state, n, params[0])
        draws = jnp.stack([s.sample(key, st, n, p) for s, st, p in zip(self.samplers, sampler_state, params)])
        which = jnp.round(hyper.curricula[self.name]["goal_sampler"]).astype(jnp.int32)
        which = jnp.clip(which, 0, len(self.samplers) - 1)
        return draws[which]

    def _update(self, sampler_state, goals, comps, valid, hyper: Hyper):
        params = self._params(hyper)
        if not self.switch:
            return self.samplers[0].update(sampler_state, goals, comps, params[0], valid)
        return tuple(s.update(st, goals, comps, p, valid) for s, st, p in zip(self.samplers, sampler_state, params))

    def tree(self, state: GoalState):
        """The SAGG tree of a learner (the observer tree under 'switch')."""
        return state.sampler[0] if self.switch else state.sampler

    # ------------------------------------------------------------------ the curriculum
    def init(self, hyper: Hyper, key, env_state):
        key, k_goal = jax.random.split(key)
        sampler_state = self._init_samplers()
        # The first episodes' goals come from the sampler too (an empty tree draws uniformly).
        first = self.sample(k_goal, sampler_state, self.num_envs, hyper)
        loop = dict(env_state.info[LOOP], goal_pending=first)
        env_state = self.after_reset(env_state.replace(info=dict(env_state.info, **{LOOP: loop})))
        mat = (G.maturation_init(maturation_params(hyper, self.groups), self.config.maturation_window)
               if self.maturation else None)
        return GoalState(sampler_state, mat), key, env_state

    def start_rollout(self, state: GoalState, key, hyper: Hyper):
        horizon = self.config.rollout_length
        key, k_goal = jax.random.split(key)
        pending = self.sample(k_goal, state.sampler, horizon * self.num_envs, hyper).reshape(horizon, self.num_envs, -1)
        plan = {"pending": pending}
        if self.maturation:
            plan["ranges"] = jnp.broadcast_to(joint_range(state.maturation, hyper, self.groups),
                                              (self.num_envs, self.groups))
        return plan, pending, key

    def before_step(self, state, plan, x, env_state, ctx, hyper: Hyper) -> Dict[str, jax.Array]:
        written = {"goal_pending": x}
        if self.maturation:
            written["joint_range"] = plan["ranges"]
        return written

    def record(self, env_state) -> Dict[str, jax.Array]:
        return {k: env_state.metrics[k] for k in ATTEMPT_METRICS}

    @property
    def action_ranges(self) -> bool:
        return bool(self.maturation)

    def inputs_at(self, state: GoalState, env_state, train_state, hyper: Hyper) -> Dict[str, jax.Array]:
        """The body at that age (McSAGG: the clock's joint ranges); the goals are the rollout's own."""
        if not self.maturation:
            return {}
        n = env_state.info[LOOP]["joint_range"].shape[0]
        return {"joint_range": jnp.broadcast_to(joint_range(state.maturation, hyper, self.groups), (n, self.groups))}

    def after_rollout(self, state: GoalState, traj, plan, ctx, hyper: Hyper):
        att = traj["record"]
        dim, capacity = self.env.goal_dim, self.capacity
        g = att["goal"].reshape(-1, dim)  # [T * B, D], time-major: the buffer keeps time order
        c = att["competence"].reshape(-1)
        done = att["attempt_done"].reshape(-1) > 0
        n = done.sum()
        slot = jnp.where(done, jnp.cumsum(done) - 1, capacity)  # beyond the buffer: dropped
        buf_g = jnp.zeros((capacity, dim), g.dtype).at[slot].set(g, mode="drop")
        buf_c = jnp.zeros((capacity,), c.dtype).at[slot].set(c, mode="drop")
        valid = jnp.arange(capacity) < n
        sampler_state = self._update(state.sampler, buf_g, buf_c, valid, hyper)
        per_attempt = lambda x: jnp.where(n > 0, (x * done).sum() / jnp.maximum(n, 1), jnp.nan)  # noqa: E731
        st = self.samplers[0].stats(sampler_state[0] if self.switch else sampler_state)
        metrics = {
            "goal_reachable_frac": self.env.reachable(plan["pending"]).mean(),
            "attempt_reachable_frac": per_attempt(att["reachable"].reshape(-1)),
            "competence": per_attempt(c),
            "attempts": n,
            "attempts_dropped": jnp.maximum(n - capacity, 0),
            "goal_leaves": st["n_leaves"], "goal_splits": st["n_splits"],
            "goal_capacity_hits": st["capacity_hits"], "goal_points": st["points_inserted"],
        }
        mat = state.maturation
        if self.maturation:
            mat = G.maturation_update(mat, buf_c, maturation_params(hyper, self.groups), valid)
            ranges = plan["ranges"][0]
            metrics.update(psi=mat.psi, competence_progress=mat.progress,
                           **{name: ranges[j] for j, name in enumerate(range_metric_names(self.groups))})
        return GoalState(sampler_state, mat), {k: jnp.asarray(v, jnp.float32) for k, v in metrics.items()}

    def evaluator(self, act: Callable, wrap_env: Callable) -> Callable:
        """evaluate(learner_state, goal_state, hyper, goals [G, D]) -> {name: [G]}: the deterministic policy
        `act(learner, obs)` for one episode from rest at each goal, with the body as it is at that age (McSAGG: the
        clock's current joint ranges). `eval_error`: the final distance of `env.achieved` to the goal;
        `eval_closest`: the closest over the episode; `eval_success`: 1.0 where the closest came within
        `env.success_radius` (success-any, JaxGCRL's `success`); `eval_time_near`: the fraction of the episode's
        decisions that ended within it (JaxGCRL's `success_easy`, as a fraction of the episode)."""
        env, maturation, groups = self.env, self.maturation, self.groups
        radius = env.success_radius

        def evaluate(learner, state: GoalState, hyper: Hyper, goals: jax.Array) -> Dict[str, jax.Array]:
            n = goals.shape[0]
            ev = wrap_env(n)
            s = ev.reset(jax.random.split(jax.random.PRNGKey(0), n))  # the arm starts at rest whatever the key
            s = jax.vmap(env.with_goal)(s, goals)
            written = {"goal_pending": goals}  # a touch that retargets keeps the same goal
            if maturation:
                written["joint_range"] = jnp.broadcast_to(joint_range(state.maturation, hyper, groups), (n, groups))

            def body(carry, _):
                s, best, near = carry
                s = s.replace(info=dict(s.info, **{LOOP: dict(s.info[LOOP], **written)}))
                s = ev.step(s, act(learner, s.obs))
                dist = jnp.linalg.norm(env.achieved(s) - goals, axis=-1)
                return (s, jnp.minimum(best, dist), near + (dist <= radius)), None

            start = jnp.linalg.norm(env.achieved(s) - goals, axis=-1)
            length = env.config.episode_length
            (s, best, near), _ = jax.lax.scan(body, (s, start, jnp.zeros_like(start)), None, length=length)
            return {"eval_error": jnp.linalg.norm(env.achieved(s) - goals, axis=-1), "eval_closest": best,
                    "eval_success": (best <= radius).astype(jnp.float32), "eval_time_near": near / length}

        return evaluate


CURRICULA: list = []
"""The registered curriculum classes, in the order the loop runs them (`register_curriculum`)."""


def register_curriculum(cls) -> None:
    """Add a curriculum class (a `Curriculum`): `name`, `metrics`, `params` (its traced parameters: name ->
    (default, doc); every Hyper then carries them under `Hyper.curricula[name]`, and they are its `fields`),
    `columns` (those the learner table always records), `names` ({field: value -> text} for condition names), the
    static `applies(config, env)`, `effective(values, config)`, `why_inactive(config)`, `why_same(raw, config)`, a
    constructor `cls(config, env, num_envs, after_reset)` and the instance functions of the module docstring."""
    if any(c.name == cls.name for c in CURRICULA):
        raise ValueError(f"a curriculum named {cls.name!r} is registered already")
    register_params(cls.name, {k: default for k, (default, _) in cls.params.items()})
    cls.fields = tuple(cls.params)
    CURRICULA.append(cls)


def add_flags(parser) -> None:
    """Every registered curriculum's `train.py` flags, each curriculum in an argparse group of its own."""
    for cls in CURRICULA:
        cls.add_flags(parser.add_argument_group(f"curriculum {cls.name!r} ({cls.__name__})"))


def from_flags(args) -> Dict[str, Dict[str, Any]]:
    """What every registered curriculum's flags set, merged: {"config", "defaults", "hyper", "grid": {...}}."""
    out: Dict[str, Dict[str, Any]] = {"config": {}, "defaults": {}, "hyper": {}, "grid": {}}
    for cls in CURRICULA:
        for part, values in cls.from_flags(args).items():
            out[part].update(values)
    return out


def integer_fields() -> Tuple[str, ...]:
    """The traced fields whose sweep values are whole numbers, over every registered curriculum."""
    return tuple(f for cls in CURRICULA for f in cls.integer_fields)


def examples() -> Tuple[str, ...]:
    return tuple(e for cls in CURRICULA for e in cls.examples)


def curricula_for(config: Config, env, num_envs: int, after_reset: Callable) -> Tuple:
    """The curricula that apply to `env` under `config`, in the order the loop runs them."""
    return tuple(cls(config, env, num_envs, after_reset) for cls in active(config, env))


def active(config: Config, env=None) -> Tuple[type, ...]:
    """The curriculum classes that apply to a run (`env`: its env object, by default `sra.envs.spec(config)`'s), in
    the order the loop runs them: what host code reads of them (`name`, `names`, `summary`) needs no instance."""
    if env is None:
        from sra import envs
        env = envs.spec(config).env
    return tuple(cls for cls in CURRICULA if cls.applies(config, env))


def check_hyper(config: Config, hyper: Hyper, env) -> None:
    """Host-side check of the traced curriculum and env parameters (any leading learner axis): a ValueError naming
    the value, before anything is compiled."""
    h = jax.device_get(hyper)
    a = lambda x: np.asarray(x, np.float64)  # noqa: E731
    if h.env:
        traced = tuple(getattr(env, "traced_params", ()))
        unknown = sorted(set(h.env) - set(traced))
        if unknown:
            raise ValueError(f"Hyper.env sets {unknown}, which env {config.env!r} cannot vary per learner; "
                             f"valid: {', '.join(traced) or 'none'}")
    if np.any(a(h.min_lesson_length) < 0) or np.any(~np.isin(a(h.onset_gating), (0.0, 1.0))):
        raise ValueError(f"Hyper.onset_gating must be 0 or 1 and min_lesson_length >= 0; got "
                         f"{np.unique(a(h.onset_gating)).tolist()}, {np.unique(a(h.min_lesson_length)).tolist()}")
    if config.goals != "none":
        values = {k: a(v) for k, v in h.curricula[GoalCurriculum.name].items()}
        for kind in (config.switch_samplers if config.goals == "switch" else (config.goals,)):
            if kind in G.sampler_names():
                G.traced_params(kind, values)  # each sampler checks its own values (a ValueError naming them)
    if config.goals == "switch":
        which = a(h.goal_sampler)
        n = len(config.switch_samplers)
        if np.any((which != np.round(which)) | (which < 0) | (which >= n)):
            raise ValueError(f"Hyper.goal_sampler={np.unique(which).tolist()} must index switch_samplers "
                             f"{config.switch_samplers} (an integer 0..{n - 1})")
    if config.maturation:
        G.MaturationParams(rates=np.stack([a(h.mat_rate_proximal), a(h.mat_rate_distal)], -1), r_min=a(h.mat_r_min),
                           psi0=a(h.mat_psi0), lam=a(h.mat_lam), maxinc=a(h.mat_maxinc))


register_curriculum(PenaltyOnset)
register_curriculum(GoalCurriculum)


def _more_sampler_params(params) -> None:
    """A sampler registered after import brings its traced parameters to the goal curriculum."""
    new = {k: v for k, v in params.items() if k not in GoalCurriculum.params}
    if new:
        GoalCurriculum.params = {**GoalCurriculum.params, **new}
        GoalCurriculum.fields = tuple(GoalCurriculum.params)
        register_params(GoalCurriculum.name, {k: default for k, (default, _) in new.items()})


G.on_new_params(_more_sampler_params)
