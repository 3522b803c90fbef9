"""The critical-period study of de Kleijn et al. (2022): movement-penalty onset × entropy × seeds.

Every (onset, entropy, seed) learner is one row of a single batched program (`sra.sweep.run`): 4 onsets
× 2 entropies × 5 seeds = 40 learners in the paper, each 20 envs × 6M learner steps with ML-Agents' PPO.

    python train.py --sweep critical_period                      # the paper's grid, 5 seeds
    python train.py --sweep critical_period --seeds 100          # 800 learners
    python train.py --sweep critical_period --onsets 0:3000000:100000 --entropies 5e-3   # fine onset map
"""

NAME = "critical_period"
DESCRIPTION = "penalty onset {0, 400K, 800K, 2M} x entropy {0, 5e-3} x seeds, 6M steps, 20 envs per learner"
DEFAULTS = {
    "preset": "mlagents",            # the paper's learner
    "steps": 6_000_000,              # the paper analyses 5M-6M
    "onsets": (0, 400_000, 800_000, 2_000_000),
    "entropies": (0.0, 5e-3),        # "no curiosity" vs ML-Agents' default
    "seeds": 5,                      # runs per condition in the paper
    "penalty": 1e-3,
}


def axes(onsets, entropies):
    """The grid's Hyper axes, in the order conditions are enumerated (onset-major)."""
    return {"onset": [float(o) for o in onsets], "entropy": [float(e) for e in entropies]}
