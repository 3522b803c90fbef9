"""PPO learns on a CPU budget: the paper's task (touches per episode rise well above a random policy's) and the
smallest goal task (the point mass reaches its held-out goals)."""

import numpy as np

from sra import sweep
from sra.config import preset


def test_reacher_learns_within_a_cpu_budget():
    # `python train.py`'s learner (the paper's, penalty from 400K steps) on the `realtime` env preset (ISI 250
    # physics steps: ~12 touches per episode once learnt, so learning shows in touches; the paper preset allows
    # about one touch per episode). 1.5M learner steps. The arm steps on its hand-derived dynamics (env field
    # `dynamics='analytic'`, equal to MJX's step within 1e-4 over 1000 decisions: test_hinge_chain), which halves
    # this test's compile and run (51 s against 98 s with MJX on the 2-core CPU, 2026-12-24); MJX's own path is
    # pinned by test_golden. Measured then (seed 0, the suite's XLA flags): touches per episode 1.88 over the first
    # 10 updates and 6.7 over the last 40 (thresholds below: 2.8 and 3.9), response time 363 -> 76 decisions; with
    # MJX's step 2.05 -> 9.2 touches, 339 -> 43 decisions (same seed: one learner is chaotic, so the two steps'
    # float-rounding differences alone grow into different policies, as two seeds would).
    cfg, h = preset("cpu", total_steps=1_500_000, env_preset="realtime", env_overrides=(("dynamics", "analytic"),))
    res = sweep.run(cfg, sweep.grid(h, seeds=[0]), progress=False)
    touches = res.metrics["touches"][0]
    # The first updates act with the untrained policy: random Gaussian actions (std 1/3 after ML-Agents'
    # clip to [-3, 3] / 3). Their touches per episode are the random baseline.
    random_policy = np.nanmean(touches[:10])
    trained = np.nanmean(touches[-40:])
    assert 1.0 < random_policy < 5.0, random_policy
    assert trained > 1.5 * random_policy and trained > random_policy + 2.0, (random_policy, trained)
    # Faster responses, too: decisions from target onset to touch fall.
    rt = res.metrics["response_time"][0]
    assert np.nanmean(rt[-40:]) < 0.8 * np.nanmean(rt[:10])


def test_point_mass_learner_reaches_its_held_out_goals():
    # The smallest goal task checks the goal-conditioned loop itself: the brax learner with oracle goals (uniform
    # within reach) on the point mass, one seed, 204,800 learner steps (10 updates, about a minute of 2-core CPU).
    # Its deterministic policy is tested on the env's 64 held-out goals (their own seed, never drawn in training)
    # before training and after it. In results/goal_reacher_diagnosis (`pm_brax`: 3 seeds) it touched 92-100 % of
    # them after 102K steps and all of them from 205K on; the untrained policy touches few.
    from sra.analysis import goals as GA
    from sra.loop import cached_trainer
    from sra.programs import compile_programs

    cfg, h = preset("brax", env="point_mass", goals="reachable", total_steps=204_800, updates_per_chunk=10)
    h = h.replace(penalty=np.float32(0.0), onset=np.float32(0.0))  # no movement-penalty curriculum here
    learners = sweep.grid(h, seeds=[0])
    goals = cached_trainer(cfg).env.held_out_goals(64)
    hook = GA.evaluation_hook(cfg, learners, None, goals)
    programs = compile_programs(cfg, learners.size)
    hyper = programs.place(learners.hyper)  # as sweep.run places them, so the run below compiles nothing again
    untrained = hook(0, programs.init(hyper, programs.place(learners.keys())), hyper)["eval_success"][0]
    res = sweep.run(cfg, learners, None, progress=False, on_chunk=hook)
    success = res.metrics["eval_success"][0]
    trained = success[np.isfinite(success)][-1]
    assert res.metrics["learner_steps"][0][-1] == 204_800
    assert untrained < 0.5, untrained
    assert trained >= 0.9, (untrained, trained)
