"""Goal exploration by concept: the region tree of SAGG-RIAC / R-IAC (`tree`), the uniform and fixed-target
baselines (`baselines`), competence (`competence`), the maturational clock (`maturation`) and one interface over
the samplers (`samplers.make_sampler`). All pure, jittable and vmappable; their states live in the training state.

Every sampler is three pure functions over a pytree state:

    state = init(...)
    goals = sample(key, state, n, params)                      # goals: [n, D]
    state = update(state, goals, competences, params)          # goals: [n, D], competences: [n]
    state = update(state, goals, competences, params, valid)   # only where valid [n] holds (a fixed-size buffer)

The names below are re-exported so that `from sra import goals as G; G.update(...)` reads as one module.
"""

from sra.goals.baselines import (TargetsState, UniformState, reachable_sample, targets_init, targets_sample,
                                 targets_update, uniform_init, uniform_sample, uniform_update)
from sra.goals.competence import COMPETENCE_KINDS, competence
from sra.goals.maturation import (MaturationParams, MaturationState, joint_ranges, maturation_init,
                                  maturation_update, sensor_noise)
from sra.goals.samplers import (SAMPLERS, Sampler, all_params, make_sampler, on_new_params, register_sampler,
                                sampler_names, sampler_params, traced_params)
from sra.goals.tree import (MODES, Buffer, Choice, Draws, SaggConfig, SaggParams, SaggState, chronological, compact,
                            draw, init, interest, sample, sample_from, selection_probabilities, stats, update)

__all__ = [
    "COMPETENCE_KINDS", "MODES", "SAMPLERS", "Buffer", "Choice", "Draws", "MaturationParams", "MaturationState",
    "SaggConfig", "SaggParams", "SaggState", "Sampler", "TargetsState", "UniformState", "chronological", "compact",
    "competence", "draw", "init", "interest", "joint_ranges", "make_sampler", "maturation_init", "maturation_update",
    "reachable_sample", "register_sampler", "all_params", "on_new_params", "sampler_params", "traced_params", "sample", "sample_from", "sampler_names", "selection_probabilities", "sensor_noise", "stats", "targets_init", "targets_sample",
    "targets_update", "uniform_init", "uniform_sample", "uniform_update", "update",
]
