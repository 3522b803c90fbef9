"""The critical-period study of de Kleijn et al. (2022): movement-penalty onset × entropy coefficient × seeds.

Every (onset, β, seed) learner is one row of a single batched program (`sra.sweep.run`): 4 onsets × 2 entropy
coefficients × 5 seeds = 40 learners in the paper, each 20 envs × 6M learner steps with ML-Agents' PPO.

    python train.py --sweep critical_period                      # the paper's grid, 5 seeds
    python train.py --sweep critical_period --seeds 100          # 800 learners
    python train.py --sweep critical_period --onsets 0:3000000:100000 --entropy-coefs 5e-3   # fine onset map
    python train.py --sweep critical_period --grid penalty=0.001,0.004   # any traced field as an axis
"""

from sra import analysis
from sra.study import Study, register

STUDY = register(Study(
    name="critical_period",
    description="penalty onset {0, 400K, 800K, 2M} x entropy coefficient {0, 5e-3} x seeds, 6M steps, 20 envs per "
                "learner",
    preset="mlagents",  # the paper's learner
    steps=6_000_000,    # the paper analyses 5M-6M
    seeds=5,            # runs per condition in the paper
    hyper={"penalty": 1e-3},
    grid={"onset": (0.0, 400_000.0, 800_000.0, 2_000_000.0), "entropy_coef": (0.0, 5e-3)},
    analyse=analysis.analyse,
    module="sra.analysis",
))
