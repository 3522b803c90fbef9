"""Goal babbling with inverse models, as the slides' experiments ran it: kinematic arms (explauto's simple_arm
and a higher-DOF one), the MJX walker's motor primitives as an expensive environment, nearest-neighbour and
local linear sensorimotor models over a fixed-capacity memory, and the exploration strategies (random motor,
random goal, SAGG-RIAC with the `sra.goals` tree, McSAGG, the full goal-directed SAGG-RIAC, R-IAC in motor
space) — each a pure init / propose / learn, so one experiment is one `lax.scan` and a study is every strategy ×
hundreds of seeds in one program.

    from sra import babbling as B
    env = B.make_arm("high_dim_high_s_range")
    ev = B.inverse_error(env, env.sample_reachable(jax.random.PRNGKey(12345), 100))
    res = B.run_study(env, ["motor", "goal", "sagg"], ev, seeds=range(100), n_actions=10_000, eval_every=100)
"""

from sra.babbling.envs import ARM_PRESETS, PlanarArm, arm_lengths, forward_kinematics, joint_positions, make_arm
from sra.babbling.experiment import (both_errors, check_budget, forward_error, inverse_error, reach_error, run, run_study,
                                     run_together, study_program)
from sra.babbling.memory import Memory, k_nearest, memory_add, memory_init, nearest, sq_distances
from sra.babbling.models import LocalLinear, explore, local_linear, nn_forward, nn_inverse, pinv_step
from sra.babbling.strategies import (COMPETENCES, STRATEGIES, Proposal, SaggRiacConfig, Strategy, StrategyConfig,
                                     make_strategy)

__all__ = [
    "ARM_PRESETS", "COMPETENCES", "both_errors", "reach_error", "LocalLinear", "Memory", "PlanarArm", "Proposal", "STRATEGIES", "SaggRiacConfig",
    "Strategy", "StrategyConfig", "arm_lengths", "check_budget", "explore", "forward_error", "forward_kinematics",
    "inverse_error", "joint_positions", "k_nearest", "local_linear", "make_arm", "make_strategy", "memory_add",
    "memory_init", "nearest", "nn_forward", "nn_inverse", "pinv_step", "run", "run_study", "run_together", "sq_distances",
    "study_program",
]
