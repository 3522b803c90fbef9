"""PPO learns the paper's task on a CPU budget: touches per episode rise well above a random policy's."""

import numpy as np

from sra import sweep
from sra.config import preset


def test_reacher_learns_within_a_cpu_budget():
    # `python train.py`'s learner (the paper's, penalty from 400K steps) on the `realtime` env preset (ISI 250
    # physics steps: ~13 touches per episode once learnt, so learning shows in touches within 2.5M learner steps,
    # about a minute of 2-core CPU time; the paper preset allows about one touch per episode).
    cfg, h = preset("cpu", total_steps=2_500_000, env_preset="realtime")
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
