"""Write tests/golden/first_updates.npz: the first updates' metrics of small runs of every env (the golden-run
test's reference; see tests/test_golden.py). Regenerate only when a change is meant to alter the numbers, and
only the cases it alters (the others keep their recorded arrays):

    python tests/golden/make_golden.py                       # every case
    python tests/golden/make_golden.py goal_reacher walker   # these cases; the rest as recorded
"""

import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))

SHORT = (("episode_length", 40), ("touch_radius", 9.5))
CASES = {
    # name: (Config overrides, Hyper overrides, conditions or None)
    "reacher": (dict(env="sequential_reacher", env_preset="realtime", env_overrides=SHORT + (("isi", 24),)),
                dict(onset=128.0), None),
    "reacher_unity_values": (dict(env="sequential_reacher", env_preset="realtime",
                                  env_overrides=(("move_penalty_per", "physics_step"),) + SHORT + (("isi", 10),)),
                             dict(onset=128.0), None),
    "reacher_paper": (dict(env="sequential_reacher", env_preset="paper", env_overrides=SHORT + (("isi", 60),)),
                      dict(onset=0.0),
                      [{"name": "paper"}, {"name": "unity", "env_preset": "unity"},
                       {"name": "gated", "onset_gating": 1.0, "min_lesson_length": 8.0}]),
    "goal_reacher": (dict(env="goal_reacher", goals="sagg"), dict(onset=128.0), None),
    "goal_reacher_mat": (dict(env="goal_reacher", goals="switch", maturation=True), dict(onset=128.0), None),
    "walker": (dict(env="walker", env_overrides=(("episode_length", 40),)), dict(onset=128.0), None),
}
SEEDS = (0, 1)
UPDATES = 4


def run_case(name):
    from sra import sweep
    from sra.config import preset
    cfg_over, hyper_over, conditions = CASES[name]
    cfg, h = preset("tiny", total_steps=UPDATES * 128, **cfg_over)
    h = h.replace(**{k: np.float32(v) for k, v in hyper_over.items()})
    if conditions is None:
        learners = sweep.grid(h, list(SEEDS))
    else:
        learners = sweep.from_conditions(h, list(SEEDS), conditions, config=cfg)
    return {k: np.asarray(v) for k, v in sweep.run(cfg, learners, None, progress=False).metrics.items()}


def main(names=None):
    path = os.path.join(HERE, "first_updates.npz")
    unknown = sorted(set(names or ()) - set(CASES))
    if unknown:
        raise SystemExit(f"unknown golden case {unknown[0]!r}; the cases are {', '.join(CASES)}")
    arrays = {}
    if names:  # keep every other case's recorded arrays
        with np.load(path) as old:
            arrays = {k: old[k] for k in old.files if k.split("/", 1)[0] not in names}
    for name in names or CASES:
        for k, v in run_case(name).items():
            arrays[f"{name}/{k}"] = v
        print(name, "done")
    np.savez_compressed(path, **arrays)


if __name__ == "__main__":
    main(sys.argv[1:])
