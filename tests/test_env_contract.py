"""The env contract (sra/envs/base.py), checked for every registered env: a new env passes these without a test
of its own. One jitted program per env steps the training loop's stack (`wrap_for_training`: auto-reset, episode
statistics, batched; 2 learners x 2 envs under jit(vmap), as the loop runs it) with random actions for more than
two episodes, and records what the loop and the renderer read; every test below reads that one recording.
"""

import contextlib
import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from brax.envs.base import State
from mujoco import mjx

from cli_helpers import green
from sra import agent, envs, render
from sra.envs.base import LOOP, EpisodeStat, MjxTask, episode_stats_of, loop_inputs_of
from sra.envs.wrappers import wrap_for_training

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

PENDULUM_XML = """
<mujoco>
  <option timestep="0.02"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom type="plane" size="2 2 0.1" rgba="0.8 0.8 0.8 1"/>
    <body pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.04" rgba="0.2 0.4 0.9 1"/>
    </body>
  </worldbody>
  <actuator><motor joint="hinge" gear="2" ctrlrange="-1 1"/></actuator>
</mujoco>
"""


@dataclasses.dataclass(frozen=True)
class PendulumConfig:
    dt: float = 0.02
    substeps: int = 2
    episode_length: int = 200

    def validate(self):
        return self


class TaskOnlyPendulum(MjxTask):
    """An env as a new contributor writes it: its task alone (`reset_task`, `step_task`; no rng, clock,
    truncation, loop inputs or zero metrics), the rest kept by `MjxTask`."""

    episode_stats = (EpisodeStat("upright", "cos", per="length", label="mean cos(angle)"),)
    step_metrics = ("cos",)

    def __init__(self, config=PendulumConfig()):
        super().__init__(config, mujoco.MjModel.from_xml_string(PENDULUM_XML))
        self._data0 = mjx.put_data(self.mj_model, mujoco.MjData(self.mj_model))

    @property
    def action_size(self):
        return 1

    def reset_task(self, key):
        data = self._data0.replace(qpos=jax.random.uniform(key, (1,), minval=-0.5, maxval=0.5))
        return State(data, self._obs(data, {}), jnp.float32(0.0), jnp.float32(0.0), {}, {})

    def step_task(self, state, action):
        data = self.simulate(state.pipeline_state.replace(ctrl=jnp.clip(action, -1.0, 1.0)))[0]
        cos = jnp.cos(data.qpos[0])
        return state.replace(pipeline_state=data, obs=self._obs(data, state.info), reward=-cos,
                             metrics=dict(state.metrics, cos=cos))

    def _obs(self, data, info):
        return jnp.concatenate([jnp.cos(data.qpos), jnp.sin(data.qpos), data.qvel]).astype(jnp.float32)


TASK_ONLY = "task_only_pendulum"
"""Registered only while its fixture instance runs (so no other test module sees it)."""


@contextlib.contextmanager
def registered_task_only():
    envs.register(TASK_ONLY, TaskOnlyPendulum, PendulumConfig, {"paper": {}})
    try:
        yield
    finally:
        for table in (envs._REGISTRY, envs._LEARNER, envs._NOTES):
            table.pop(TASK_ONLY, None)
        envs._spec.cache_clear()

BATCH = 2
LEARNERS = 2
SHORT = 5
"""Decisions per episode for the test (an env's episode_length is cut to this, so auto-resets happen)."""


def short_env(name):
    env = envs.make(name)
    length = getattr(env.config, "episode_length", None)
    return envs.make(name, episode_length=SHORT) if length is not None and length > SHORT else env


@pytest.fixture(scope="module", params=envs.names() + (TASK_ONLY,))
def recorded(request):
    with contextlib.ExitStack() as stack:
        if request.param == TASK_ONLY:
            stack.enter_context(registered_task_only())
        yield _record(request.param)


def _record(name):
    env = short_env(name)
    stack = wrap_for_training(env, BATCH)
    length = getattr(env.config, "episode_length", SHORT)
    steps = 2 * length + 1

    def roll(first, k_run):
        def step(s, k):
            action = jax.random.uniform(k, (BATCH, env.action_size), minval=-1.0, maxval=1.0)
            nxt = stack.step(s, action)
            out = {"obs": nxt.obs, "reward": nxt.reward, "done": nxt.done, "truncation": nxt.info["truncation"],
                   "metrics": nxt.metrics, "qpos": s.pipeline_state.qpos,
                   "scene": jax.vmap(env.render_scene)(s)}
            return nxt, out

        last, out = jax.lax.scan(step, first, jax.random.split(k_run, steps))
        return first, last, out

    def run(keys):
        k_reset, k_run = jnp.moveaxis(jax.vmap(jax.random.split)(keys), 1, 0)
        # The learners' first states come out of their own vmap, so every leaf has the learner axis when the rollout
        # is vmapped: its scan's carry is batched from the start, and jax batches the scan body once instead of
        # twice (a reset's key-independent leaves are unbatched inside one vmap over both).
        first = jax.vmap(lambda k: stack.reset(jax.random.split(k, BATCH)))(k_reset)
        return jax.vmap(roll)(first, k_run)

    # Two learners x BATCH envs under jit(vmap(...)), as the training loop runs the stack; the tests read learner 0
    # and check that the other learner's randomness differs.
    first, last, out = jax.device_get(jax.jit(run)(jax.random.split(jax.random.PRNGKey(0), LEARNERS)))
    assert not np.array_equal(out["reward"][0], out["reward"][1]), name
    learner0 = lambda tree: jax.tree.map(lambda x: x[0], tree)  # noqa: E731
    return name, env, length, learner0(first), learner0(last), learner0(out)


def test_reset_and_step_shapes(recorded):
    name, env, _, first, last, out = recorded
    assert first.obs.shape == (BATCH, env.observation_size) and first.obs.dtype == np.float32, name
    assert out["obs"].shape[1:] == (BATCH, env.observation_size), name
    assert out["reward"].shape[1:] == out["done"].shape[1:] == (BATCH,), name
    assert np.isfinite(out["obs"]).all() and np.isfinite(out["reward"]).all(), name
    # The step's state has the reset's structure (lax.scan and the auto-reset's lax.cond need it).
    assert jax.tree.structure(first) == jax.tree.structure(last), name


def test_info_holds_what_the_loop_and_wrappers_read(recorded):
    name, env, _, first, _, _ = recorded
    for key in ("rng", "truncation", LOOP):
        assert key in first.info, f"{name}: info lacks {key!r}"
    declared = loop_inputs_of(env)
    for key, default in declared.items():
        got = np.asarray(first.info[LOOP][key])
        assert got.shape[1:] == np.shape(default), f"{name}: info['loop'][{key!r}] {got.shape} vs {np.shape(default)}"
    for key in getattr(env, "step_metrics", ()):
        assert key in first.metrics, f"{name}: reset lacks the declared step metric {key!r}"
        assert np.isfinite(first.metrics[key]).all(), f"{name}: {key} at reset"


def test_auto_reset_starts_a_new_episode_after_each_done(recorded):
    name, env, length, _, _, out = recorded
    done = out["done"] > 0
    ep_length = out["metrics"]["ep_length"]
    assert done.sum(axis=0).min() >= 2, f"{name}: fewer than 2 episodes ended in {len(done)} decisions"
    for b in range(BATCH):
        expected = 1.0
        for t in range(len(done)):
            assert ep_length[t, b] == expected, f"{name}: env {b} decision {t}: length {ep_length[t, b]}"
            expected = 1.0 if done[t, b] else expected + 1.0
    assert (ep_length[done] <= length).all(), name
    if env.fixed_episode_length:
        assert (ep_length[done] == env.fixed_episode_length).all(), name
    assert (done | (out["truncation"] == 0)).all(), f"{name}: a truncation without done"


def test_declared_episode_statistics_are_finite(recorded):
    name, env, _, _, _, out = recorded
    done = out["done"] > 0
    stats = [s.name for s in episode_stats_of(env)]
    assert {"return", "length"} <= set(stats), name
    for s in stats:
        values = out["metrics"][f"ep_{s}"][done]
        assert values.size and np.isfinite(values).all(), f"{name}: ep_{s} = {values}"
    # The return is the sum of the episode's rewards.
    r = out["reward"][:, 0]
    ends = np.flatnonzero(done[:, 0])
    np.testing.assert_allclose(out["metrics"]["ep_return"][ends[0], 0], r[: ends[0] + 1].sum(), rtol=1e-5,
                               atol=1e-5, err_msg=name)


def test_renders_a_frame_that_is_not_blank(gl, recorded):
    name, env, _, _, _, out = recorded
    traj = agent.Trajectory(out["qpos"][:, 0], out["reward"][:, 0], out["done"][:, 0] > 0,
                            {k: np.asarray(v)[:, 0] for k, v in out["scene"].items()}, {})
    frame = render.frames(env, traj, 64, 48, steps=[1])[0]  # the env's own camera (`render_camera`)
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8, name
    assert frame.std() > 5.0, f"{name}: a blank frame (std {frame.std():.2f})"
    if getattr(env, "goal_conditioned", False):  # the goal is drawn, in the active target's green
        assert green(render.frames(env, traj, 160, 120, steps=[1])[0]).sum() > 3, f"{name}: no goal drawn"


def test_spec_describes_the_env_without_a_trainer(recorded):
    """`envs.spec` gives host code the env's declarations (what the CLI, the learner table and the summary bins
    read) from the env object alone: nothing of a trainer is built."""
    from sra import loop, sweep
    from sra.config import preset
    name, env, _, first, _, _ = recorded
    s = envs.spec(name, episode_length=SHORT) if getattr(env.config, "episode_length", None) == SHORT else \
        envs.spec(name)
    assert s.observation_size == first.obs.shape[-1] == env.observation_size, name
    assert s.action_size == env.action_size and s.episode_stats == episode_stats_of(env), name
    assert s.loop_inputs == tuple(loop_inputs_of(env)) and s.fixed_episode_length == env.fixed_episode_length, name
    assert envs.spec(name) is envs.spec(name), "cached per env config"
    cfg, hyper = preset("tiny", env=name)
    loop.cached_trainer.cache_clear()
    sweep.default_summary_freq(cfg)
    sweep.coinciding_conditions(cfg, sweep.grid(hyper, seeds=[0, 1]))
    assert loop.cached_trainer.cache_info().currsize == 0, "host metadata built a trainer"


def test_the_base_keeps_the_contract_of_a_task_only_env():
    """What the base adds to a task's reset and step: a key, the clock, truncation at the limit only, the loop
    inputs' defaults, the NaN guard."""
    with registered_task_only():
        env = envs.make(TASK_ONLY, episode_length=3)
        s = env.reset(jax.random.PRNGKey(0))
        assert int(s.info["t"]) == 0 and float(s.info["truncation"]) == 0.0 and s.info[LOOP] == {}
        assert set(s.metrics) == {"cos", "nonfinite"} and env.observation_size == 3
        step = jax.jit(env.step)
        for t in (1, 2, 3):
            s = step(s, jnp.ones(1))
            assert int(s.info["t"]) == t and float(s.done) == float(s.info["truncation"]) == float(t == 3)
        # The eager reset's state is laid out as the step's own output: one signature, one compile.
        assert step._cache_size() == 1
        # A task that ends the episode itself: done, but no truncation (a termination: nothing to bootstrap).
        ended = env.step_task
        env.step_task = lambda state, action: ended(state, action).replace(done=jnp.float32(1.0))
        s1 = env.step(env.reset(jax.random.PRNGKey(1)), jnp.zeros(1))
        assert float(s1.done) == 1.0 and float(s1.info["truncation"]) == 0.0
        # Non-finite physics: done, zero observation and reward, flagged.
        env.step_task = lambda state, action: ended(state, action).replace(
            pipeline_state=state.pipeline_state.replace(qvel=jnp.full((1,), jnp.nan)))
        s2 = env.step(env.reset(jax.random.PRNGKey(1)), jnp.zeros(1))
        assert float(s2.done) == 1.0 and float(s2.metrics["nonfinite"]) == 1.0 and float(s2.reward) == 0.0
        assert np.all(np.asarray(s2.obs) == 0) and float(s2.info["truncation"]) == 0.0


def _run_seven_steps(stack):
    def body(s, a):
        s = stack.step(s, a)
        return s, s

    actions = jax.random.uniform(jax.random.PRNGKey(2), (7, 1, stack.action_size), minval=-1, maxval=1)
    return jax.lax.scan(body, stack.reset(jax.random.split(jax.random.PRNGKey(0), 1)), actions)[1]


def test_one_env_without_vmap_steps_the_same_as_a_batch_of_one():
    """`BatchOfOne` (sra-play's stack: no vmap, faster to trace) against `Batched(env, 1)` on the point mass,
    through two auto-resets: every leaf of every state bit for bit; and a reset from one (1-D) key splits it as
    `Batched` does."""
    env = envs.make("point_mass", episode_length=3)
    stacks = [wrap_for_training(env, 1, unbatched_one=one) for one in (False, True)]
    batched, one = (jax.jit(_run_seven_steps, static_argnums=0)(s) for s in stacks)
    assert type(stacks[1].env).__name__ == "BatchOfOne", type(stacks[1].env)
    assert np.asarray(batched.info["t"]).ravel().tolist() == [1, 2, 0, 1, 2, 0, 1]  # two auto-resets
    assert jax.tree.structure(batched) == jax.tree.structure(one)
    for a, b in zip(jax.tree.leaves(batched), jax.tree.leaves(one)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    key = jax.random.PRNGKey(5)
    from_batched, from_one = (s.reset(key) for s in stacks)
    assert jax.tree.structure(from_batched) == jax.tree.structure(from_one)
    for a, b in zip(jax.tree.leaves(from_batched), jax.tree.leaves(from_one)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_a_task_only_env_that_leaves_done_alone_resets_once_per_episode():
    """`MjxTask.step` hands the task done = 0: a task that returns `state.replace(...)` without touching `done`
    ends its episodes at the time limit only, not at every decision after its first episode."""
    with registered_task_only():
        states = jax.jit(_run_seven_steps, static_argnums=0)(
            wrap_for_training(envs.make(TASK_ONLY, episode_length=3), 1))
    assert np.asarray(states.info["t"]).ravel().tolist() == [1, 2, 0, 1, 2, 0, 1]
    assert np.asarray(states.done).ravel().tolist() == [0, 0, 1, 0, 0, 1, 0]
