"""A goal-babbling experiment as one `lax.scan`: every action proposes a command, executes it, learns from the
outcome and stores the pair; every `eval_every` actions the memory is evaluated on a held-out test set. `run`
is pure (jit it, vmap it over seeds); `run_together` runs several strategies from one key in one scan, their
memories evaluated together; `run_study` runs several strategies × many seeds as one jitted program (`run_together`
vmapped over the seeds, sharded over the devices).

Evaluations (`evaluate(memory, key) -> {name: scalar}`):
- `inverse_error(env, tests)`: explauto's 'inverse' evaluation — for each test outcome, the nearest-neighbour
  inverse model's command (no exploration noise) is executed and the distance from the test point to what it
  reached is averaged (errors [T] also returned as 'errors').
- `forward_error(tests_m, tests_s)`: a forward model's prediction error on held-out (m, s) pairs.
"""

from __future__ import annotations

import math
from typing import Callable, Dict, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from sra.babbling import memory as M
from sra.babbling.models import local_linear, nn_forward, nn_inverse, pinv_step
from sra.babbling.strategies import Strategy, StrategyConfig, make_strategy


def inverse_error(env, tests) -> Callable:
    tests = jnp.asarray(tests, jnp.float32)

    def evaluate(mem, key):
        ms = jax.vmap(lambda g: nn_inverse(mem, g))(tests)
        reached = jax.vmap(env.execute)(jax.random.split(key, tests.shape[0]), ms)
        errors = jnp.linalg.norm(tests - reached, axis=-1)
        return {"error": errors.mean(), "errors": errors}

    return evaluate


def reach_error(env, tests, micro: int = 10, k: int = 0, step: float = 0.1, max_dtheta: float = 0.2,
                ridge: float = 1e-3) -> Callable:
    """Closed-loop evaluation with the low-level controller of SAGG-RIAC, the same for every strategy: from the
    nearest-neighbour inverse model's command for each test outcome, up to `micro` corrective micro-actions
    Δm = J⁺·Δx (J fitted on the k nearest stored commands, Δx a step of at most `step` towards the test point,
    |Δm_i| ≤ max_dtheta), each executed with the env's noise; a move that lands farther than the best so far is
    undone. Error = the best distance reached. Nothing is stored: it measures what the memory knows."""
    tests = jnp.asarray(tests, jnp.float32)

    def evaluate(mem, key):
        dm = mem.m.shape[-1]
        kk = min(k or 2 * dm + 2, mem.capacity)
        lo, hi = jnp.asarray(env.m_lower), jnp.asarray(env.m_upper)

        def one(goal, key):
            keys = jax.random.split(key, micro + 1)
            m0 = nn_inverse(mem, goal)
            x0 = env.execute(keys[0], m0)

            def body(carry, key):
                m, x, best = carry
                lin = local_linear(mem, m, kk, ridge=ridge)
                dx = goal - x
                dx = dx * jnp.minimum(1.0, step / jnp.maximum(jnp.linalg.norm(dx), 1e-12))
                d = pinv_step(lin.jacobian, dx, ridge)
                d = d * jnp.minimum(1.0, max_dtheta / jnp.maximum(jnp.max(jnp.abs(d)), 1e-12))
                m2 = jnp.clip(m + d, lo, hi)
                x2 = env.execute(key, m2)
                err = jnp.linalg.norm(goal - x2)
                better = err < best
                return (jnp.where(better, m2, m), jnp.where(better, x2, x), jnp.minimum(err, best)), None

            (_, _, best), _ = jax.lax.scan(body, (m0, x0, jnp.linalg.norm(goal - x0)), keys[1:])
            return best

        errors = jax.vmap(one)(tests, jax.random.split(key, tests.shape[0]))
        return {"error": errors.mean(), "errors": errors}

    return evaluate


def both_errors(env, tests, **reach) -> Callable:
    """explauto's open-loop `inverse_error` as 'error' and the closed-loop `reach_error` as 'reach_error'."""
    open_loop, closed_loop = inverse_error(env, tests), reach_error(env, tests, **reach)

    def evaluate(mem, key):
        k1, k2 = jax.random.split(key)
        a, b = open_loop(mem, k1), closed_loop(mem, k2)
        return {"error": a["error"], "errors": a["errors"], "reach_error": b["error"], "reach_errors": b["errors"]}

    return evaluate


def forward_error(tests_m, tests_s) -> Callable:
    tests_m, tests_s = jnp.asarray(tests_m, jnp.float32), jnp.asarray(tests_s, jnp.float32)

    def evaluate(mem, key):
        pred = jax.vmap(lambda m: nn_forward(mem, m))(tests_m)
        errors = jnp.linalg.norm(pred - tests_s, axis=-1)
        return {"error": errors.mean(), "errors": errors}

    return evaluate


def check_budget(n_actions: int, eval_every: int, capacity: Optional[int] = None) -> int:
    """The memory capacity for a run of n_actions evaluated every eval_every; a clear error for impossible sizes."""
    for name, v in (("n_actions", n_actions), ("eval_every", eval_every)):
        if int(v) != v or v < 1:
            raise ValueError(f"{name}={v!r} must be an integer >= 1")
    if n_actions % eval_every:
        raise ValueError(f"n_actions={n_actions} must be a multiple of eval_every={eval_every} "
                         f"(e.g. {math.ceil(n_actions / eval_every) * eval_every})")
    capacity = n_actions if capacity is None else capacity
    if int(capacity) != capacity or capacity < 2:
        raise ValueError(f"memory capacity={capacity!r} must be an integer >= 2")
    return int(capacity)


def run(env, strategy: Strategy, evaluate: Callable, key, n_actions: int, eval_every: int,
        capacity: Optional[int] = None, record_goals: bool = True, record_tree: bool = False) -> Dict:
    """One seed's experiment (pure; static sizes). Returns
        error      [E + 1]        evaluation after 0, eval_every, 2·eval_every, ... n_actions actions
        errors     [E + 1, T]     per test point (and every other key `evaluate` returns, with [E + 1] first)
        actions    [E + 1]
        reach_frac [E]            fraction of the segment's self-generated goals that are reachable (nan: none)
        goals      [n, Ds], aimed [n]   every action's goal (record_goals)
        stats      {name: [E]}    the strategy's and the memory's statistics after each segment
        tree       {bounds [E, N, 2, Ds], is_leaf [E, N]} (record_tree, tree strategies)
    """
    return run_together(env, {"run": strategy}, evaluate, key, n_actions, eval_every, capacity, record_goals,
                        record_tree)["run"]


def run_together(env, strategies: Dict[str, Strategy], evaluate: Callable, key, n_actions: int, eval_every: int,
                 capacity: Optional[int] = None, record_goals: bool = True, record_tree: bool = False) -> Dict:
    """`run` for several strategies from the same key (common random numbers), in one scan: {name: what `run`
    returns}, each strategy's numbers those of its own `run`. The memories are evaluated together (one
    evaluation, vmapped over the strategies), so a program of many strategies holds two copies of the evaluator (the
    first evaluation and the one after each segment) instead of two per strategy."""
    capacity = check_budget(n_actions, eval_every, capacity)
    if not strategies:
        raise ValueError("run_together needs at least one strategy")
    names = list(strategies)
    n_seg = n_actions // eval_every
    k_init, k_eval0, k_run = jax.random.split(key, 3)
    mem0 = M.memory_init(capacity, len(env.m_lower), len(env.s_lower_array))
    carry0 = {n: (mem0, strategies[n].init(k_init)) for n in names}

    def segment(strategy, carry, key):
        def act(carry, key):
            mem, st = carry
            k_prop, k_exec = jax.random.split(key)
            prop = strategy.propose(k_prop, st, mem)
            s = env.execute(k_exec, prop.m)
            st = strategy.learn(st, mem, prop, s)
            mem = M.memory_add(mem, prop.m, s, prop.store)
            return (mem, st), (prop.goal, prop.aimed)

        carry, (goals, aimed) = jax.lax.scan(act, carry, jax.random.split(key, eval_every))
        mem, st = carry
        inreach = env.reachable(goals) & aimed
        frac = jnp.where(aimed.any(), inreach.sum() / jnp.maximum(aimed.sum(), 1), jnp.nan)
        out = {"reach_frac": frac, "stats": {**strategy.stats(st), **M.stats(mem)}}
        if record_goals:
            out["goals"], out["aimed"] = goals, aimed
        tree = getattr(st, "tree", None)
        if record_tree and tree is not None:
            out["tree"] = {"bounds": tree.bounds, "is_leaf": tree.is_leaf}
        return carry, out

    def evaluate_all(carry, key):
        if len(names) == 1:
            return {names[0]: evaluate(carry[names[0]][0], key)}
        mems = jax.tree.map(lambda *m: jnp.stack(m), *(carry[n][0] for n in names))
        ev = jax.vmap(evaluate, in_axes=(0, None))(mems, key)
        return {n: jax.tree.map(lambda v, i=i: v[i], ev) for i, n in enumerate(names)}

    def step(carry, key):
        k_act, k_eval = jax.random.split(key)
        new, seg = {}, {}
        for n in names:
            new[n], seg[n] = segment(strategies[n], carry[n], k_act)
        return new, (evaluate_all(new, k_eval), seg)

    ev0 = evaluate_all(carry0, k_eval0)
    _, (ev, seg) = jax.lax.scan(step, carry0, jax.random.split(k_run, n_seg))
    results = {}
    for n in names:
        s = seg[n]
        out = {k: jnp.concatenate([v[None], ev[n][k]]) for k, v in ev0[n].items()}
        out.update({"actions": jnp.arange(n_seg + 1) * eval_every, "reach_frac": s["reach_frac"],
                    "stats": s["stats"]})
        if record_goals:
            out["goals"] = s["goals"].reshape(n_actions, -1)
            out["aimed"] = s["aimed"].reshape(n_actions)
        if "tree" in s:
            out["tree"] = s["tree"]
        results[n] = out
    return results


def _seed_sharding(n: int):
    """Shard the seed axis over every device when it divides evenly (else one device)."""
    devices = np.asarray(jax.devices())
    if devices.size > 1 and n % devices.size == 0:
        return NamedSharding(Mesh(devices, ("seeds",)), PartitionSpec("seeds"))
    return None


def study_program(env, names: Sequence[str], evaluate: Callable, n_actions: int, eval_every: int,
                  config: StrategyConfig = StrategyConfig(), capacity: Optional[int] = None,
                  record_goals: bool = True, record_tree: bool = False) -> Callable:
    """jit(keys [S, 2] -> {strategy: run results with a leading [S]}): every strategy × every seed, one program."""
    check_budget(n_actions, eval_every, capacity)
    strategies = {n: make_strategy(n, env, config) for n in names}

    def program(keys):
        return jax.vmap(lambda k: run_together(env, strategies, evaluate, k, n_actions, eval_every, capacity,
                                               record_goals, record_tree))(keys)

    return jax.jit(program)


def run_study(env, names: Sequence[str], evaluate: Callable, seeds: Sequence[int], n_actions: int,
              eval_every: int, config: StrategyConfig = StrategyConfig(), **kwargs) -> Dict:
    """Every strategy in `names` × every seed (learner key = PRNGKey(seed), common random numbers across
    strategies), one compiled program; results as NumPy with a leading seed axis."""
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("run_study needs at least one seed")
    keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
    sharding = _seed_sharding(len(seeds))
    if sharding is not None:
        keys = jax.device_put(keys, sharding)
    out = study_program(env, names, evaluate, n_actions, eval_every, config, **kwargs)(keys)
    return jax.tree.map(np.asarray, out)
