"""Golden runs: the first updates' metrics of small runs of every env equal those recorded before the
task-agnostic redesign (tests/golden/make_golden.py wrote them with the code of 2026-12-15, which reproduced the
session-start code bit for bit). Same keys -> same numbers; renamed metrics are compared under their new names.

On the machine that recorded them the numbers are identical; the tolerance only absorbs XLA:CPU code generation
on other processors and dependency versions, and the suite's cheaper compiles (this module is quick_compile, -O0:
conftest.py). Two cases amplify those differences: the walker through its foot
contacts, and goal_reacher_mat through the discrete choices of its curriculum (the maturational clock, the sampler
switch; which of them was not isolated). With the same code (the commit that last passed CI and today's give
identical numbers under the same versions), new dependency versions moved them: jax 0.10.2 with mujoco-mjx 4.1.0
moved the walker by up to 6e-4 of a metric's scale in the first update and up to 9e-3 by the fourth (its policy loss,
a mean of near-cancelling terms, by 6 % of one element); mujoco-mjx 4.2.0 moved goal_reacher_mat by up to 6e-3 of a
metric's scale (its value loss; approx_kl by 2.4e-3 in the first update) and flipped one of the walker's clipped
samples (clip_fraction 15/256 -> 14/256). At -O0, the setting of this quick_compile module, newer XLAs move the
walker further: under jax 0.11.2 on one Intel Xeon host (the GPU machines' CPUs, 2026-12-25) its policy loss by up to
2.9e-2 of its scale by the third update (another such host: 3.8e-4), under jax 0.12.1 (a fresh install on Python
3.12, an AMD EPYC) its return by 12 % by the fourth. Compiled with XLA's optimisations on, as the recorded run was,
it stays within 1.5e-2 under 0.12.1 and 4.4e-3 under 0.11.2 (one clipped sample apart; on the second Xeon host,
the first was not measured so), so the walker compiles optimised here (OPTIMISED). So these two cases are compared
within a fraction of each metric's largest recorded magnitude, and a count-valued metric (clip_fraction, a share of
an update's minibatch samples) within one count: loose enough for float drift, far too tight for a change to the
loss, the rollout or the optimiser to pass.
The other four cases keep rtol 2e-4 (under mujoco-mjx 4.2.0 goal_reacher moved by at most 8e-6 of a scale), except
that an element may instead be within 1e-3 of its metric's scale: on an AMD EPYC machine (2026-12-22, same versions,
the code of the commit that had passed CI) reacher_paper's policy loss moved by 6e-6 at one element, 2.9e-3 of that
element but 2.8e-4 of the metric's scale, while every other strict case stayed within 5e-5 of a scale."""

import contextlib
import os

import numpy as np
import pytest

from cli_helpers import optimised_compile
from golden.make_golden import CASES, SEEDS, UPDATES, run_case  # tests/golden (pytest puts tests/ on sys.path)

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

GOLDEN = os.path.join(os.path.dirname(os.path.abspath(__file__)), "golden", "first_updates.npz")
RENAMED = {"range_shoulder": "range_proximal", "range_elbow": "range_distal", "entropy_coef": "entropy_coef_now"}
CHANGED = {"isi_distance_to_optimal"}
"""Metrics whose definition changed on purpose after the recording: the ISI distance is pooled over an update's ISI
decisions (an episode without ISI decisions counted as 0 in the per-episode mean before)."""
CHAOTIC = {"walker": 2e-2, "goal_reacher_mat": 2e-2}
"""Cases compared within this fraction of each metric's largest recorded magnitude (see the module's docstring)."""
STRICT_SCALE = 1e-3
"""The other cases: each element within rtol 2e-4, or within this fraction of the metric's largest recorded magnitude
(an element near zero of a mean of near-cancelling terms, as the policy loss, has no meaningful relative error)."""
OPTIMISED = {"walker"}
"""Cases compiled with XLA's optimisations on in this quick_compile module (`cli_helpers.optimised_compile`): -O0's
reordered float arithmetic, amplified through the walker's foot contacts, leaves the recorded run's envelope under
newer XLAs (see the module's docstring); the recorded numbers come from optimised programs."""
COUNTED = {"clip_fraction"}
"""Metrics that are a count over an update's minibatch samples: compared within one count in a CHAOTIC case."""


def _one_count() -> float:
    """1 / (samples an update's minibatch steps see): the step of a counted metric in the golden runs' config."""
    from sra.config import preset
    cfg, _ = preset("tiny")
    return 1.0 / (cfg.num_envs * cfg.rollout_length * cfg.num_epochs)


@pytest.fixture(scope="module")
def golden():
    with np.load(GOLDEN) as npz:
        return {k: npz[k] for k in npz.files}


@pytest.fixture(scope="module")
def runs():
    """Each case's metrics, run once in this module (the walker's also serve its training-loop test below)."""
    cache = {}

    def get(case):
        if case not in cache:
            with optimised_compile() if case in OPTIMISED else contextlib.nullcontext():
                cache[case] = run_case(case)
        return cache[case]
    return get


@pytest.mark.parametrize("case", sorted(CASES))
def test_first_updates_match_the_recorded_run(golden, runs, case):
    got = runs(case)
    want = {k.split("/", 1)[1]: v for k, v in golden.items() if k.startswith(case + "/")}
    assert want, f"no golden data for {case}"
    compared = 0
    for key, value in want.items():
        key = RENAMED.get(key, key)
        if key not in got or key in CHANGED:
            continue  # a metric the redesign dropped (e.g. the walker's always-zero reacher metrics)
        got_key = np.asarray(got[key])
        if case in CHAOTIC:
            scale = np.nanmax(np.abs(value)) if np.isfinite(value).any() else 0.0
            atol = CHAOTIC[case] * scale + 2e-6 + (1.0001 * _one_count() if key in COUNTED else 0.0)
            np.testing.assert_allclose(got_key, value, rtol=0, atol=atol, equal_nan=True,
                                       err_msg=f"{case}/{key} (within {CHAOTIC[case]} of its scale {scale:.3g})")
        else:
            scale = np.nanmax(np.abs(value)) if np.isfinite(value).any() else 0.0
            np.testing.assert_allclose(got_key, value, rtol=2e-4, atol=STRICT_SCALE * scale + 2e-6, equal_nan=True,
                                       err_msg=f"{case}/{key} (rtol 2e-4, or within {STRICT_SCALE} of its scale)")
        compared += 1
    for key in ("return", "policy_loss", "value_loss", "learner_steps"):
        assert key in got, key
    assert compared >= 15


def test_the_walker_trains_through_falls_and_time_limits(runs):
    """The joint walker in the training loop (the golden case: 2 learners, 4 updates of 4 envs x 32 decisions,
    episodes of at most 40 decisions): every env ends at least 3 episodes in its 128 decisions (falls end them
    sooner), auto-reset never misses, and the losses and the env's values stay finite (an update in which no episode
    ended reports NaN per-episode means: none ends in the first 32 decisions unless the walker falls)."""
    from sra.config import preset
    m = runs("walker")
    cfg, _ = preset("tiny")
    assert m["policy_loss"].shape == (len(SEEDS), UPDATES)
    assert np.all(m["episodes"].sum(axis=1) >= 3 * cfg.num_envs) and np.all(m["reset_misses"] == 0)
    ended = m["episodes"] > 0
    for k in ("return", "distance_moved"):  # per-episode means: NaN exactly in an update where none ended
        np.testing.assert_array_equal(np.isfinite(m[k]), ended, err_msg=k)
    for k in ("policy_loss", "value_loss", "reward_per_step"):
        assert np.all(np.isfinite(m[k])), k
    assert np.all(m["nonfinite_env"] == 0)
