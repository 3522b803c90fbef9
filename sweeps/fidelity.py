"""The faithful critical-period study: the fidelity audit's readings (docs/sequential_reacher.md) and the fine
onset map, one batched program.

Every env difference between the conditions below is a traced field of the sequential reacher
(`sra.envs.reacher.TRACED_PARAMS`: the ISI, how the penalty is charged, ISI carry-over, the hand observation, the
torque scale, the swing-rate cap) or of the curriculum (`Hyper.onset_gating`, `Hyper.penalty`), so all of them —
about 1,200 learners at 20 seeds — are rows of one `jit(vmap(train))` and cost one compile and one pass over the
GPU (the time per update grows far slower than the learner count). Groups (one REPORT.md each after `split`):

  group        env (what differs from `paper`)                    conditions                       seeds
  paper        ISI 4167 (250 frames), penalty per physics step,   onset {0,400K,800K,2M} x β {0,5e-3}   N
               carry-over, true hand (the `paper` preset)
  map          paper                                              onsets 0..3M by 100K, β 5e-3     N (shares
                                                                                                    paper's 4)
  unity        ISI 833 (50 frames), constant hand (`unity`)       onset x β as paper                N
  no_carry     paper without ISI carry-over (hypothesis 1 as the  onset x β as paper                N
               CPU test of the fidelity audit ran it)
  const_hand   paper with the constant hand observation (hyp. 7)  onsets x β 5e-3                   N/2
  gating       paper, ML-Agents' onset gating (hypothesis 5)      onsets x β 5e-3                   N/2
  penalty_*    `realtime` (ISI 250 physics steps, penalty per     onsets {0,400K,2M} x β 5e-3       N/4
               decision) at penalty 0.056 / 0.014 / 0.006 (hyp. 3)
  slow_arm     paper, swing-rate cap 3.5 rad/s (hypothesis 6)     onsets x β 5e-3                   N/4
  weak_arm     paper, torque 25 (hypothesis 6)                    onsets x β 5e-3                   N/4

    python train.py --sweep fidelity                      # N = 20 seeds: 1,185 learners x 6M steps (GPU)
    python train.py --sweep fidelity --seeds 2 --steps 20480 --preset tiny --option groups=paper,unity   # smoke
    python -m sweeps.fidelity RUN_DIR [--out results]     # split into one run directory per group + REPORTs

`--option groups=a,b` picks a subset. A learner's key is PRNGKey(seed) in every condition (common random numbers).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
from typing import Dict, List, Mapping, Optional, Sequence

import numpy as np

PAPER_ONSETS = (0.0, 400_000.0, 800_000.0, 2_000_000.0)
ENTROPIES = (0.0, 5e-3)
MAP_ONSETS = tuple(float(x) for x in np.arange(0, 3_000_001, 100_000))
GROUPS = ("paper", "map", "unity", "no_carry", "const_hand", "gating", "penalty_0.056", "penalty_0.014",
          "penalty_0.006", "slow_arm", "weak_arm")
HYPOTHESES = {
    "paper": "1: ISI in frames (250 frames = 4167 physics steps), penalty per physics step, with the original's "
             "ISI carry-over (the `paper` preset)",
    "map": "the fine onset map under the `paper` preset (β 5e-3)",
    "unity": "2: the public code's 50 frames (833 physics steps) and constant hand observation (the `unity` preset)",
    "no_carry": "1 without ISI carry-over, true hand (the fidelity audit's CPU test of hypothesis 1; hypothesis 4's "
                "other arm)",
    "const_hand": "7: the constant hand observation in the paper preset",
    "gating": "5: ML-Agents 0.17's onset semantics (100 finished episodes before a lesson change, the new penalty "
              "at each env's next episode start) in the paper preset",
    "penalty_0.056": "3: penalty economics at the old ISI (`realtime` preset) with penalty 0.056",
    "penalty_0.014": "3: penalty economics at the old ISI (`realtime` preset) with penalty 0.014",
    "penalty_0.006": "3: penalty economics at the old ISI (`realtime` preset) with penalty 0.006",
    "slow_arm": "6: arm speed, swing-rate cap 3.5 rad/s in the paper preset",
    "weak_arm": "6: arm speed, torque scale 25 in the paper preset",
}


def _grid(group: str, onsets, entropies, seeds, **fields) -> List[Dict]:
    out = []
    for e in entropies:
        for o in onsets:
            out.append({"group": group, "onset": float(o), "entropy_coef": float(e), "seeds": list(seeds), **fields})
    return out


def conditions(seeds: Sequence[int], groups: Sequence[str] = GROUPS) -> List[Dict]:
    """The study's conditions (each with its group, Hyper fields, env fields and seeds), in group order."""
    unknown = sorted(set(groups) - set(GROUPS))
    if unknown:
        raise ValueError(f"unknown fidelity group(s) {unknown}; valid: {', '.join(GROUPS)}")
    seeds = [int(s) for s in seeds]
    half, quarter = seeds[: max(1, math.ceil(len(seeds) / 2))], seeds[: max(1, math.ceil(len(seeds) / 4))]
    out: List[Dict] = []
    for g in groups:
        if g == "paper":
            out += _grid(g, PAPER_ONSETS, ENTROPIES, seeds, env_preset="paper")
        elif g == "map":
            rest = [o for o in MAP_ONSETS if o not in PAPER_ONSETS or "paper" not in groups]
            out += _grid(g, rest, (5e-3,), seeds, env_preset="paper")
        elif g == "unity":
            out += _grid(g, PAPER_ONSETS, ENTROPIES, seeds, env_preset="unity")
        elif g == "no_carry":
            out += _grid(g, PAPER_ONSETS, ENTROPIES, seeds, env_preset="paper", env={"isi_carry_over": False})
        elif g == "const_hand":
            out += _grid(g, PAPER_ONSETS, (5e-3,), half, env_preset="paper", env={"hand_obs": "constant"})
        elif g == "gating":
            out += _grid(g, PAPER_ONSETS, (5e-3,), half, env_preset="paper", onset_gating=1.0)
        elif g.startswith("penalty_"):
            out += _grid(g, (0.0, 400_000.0, 2_000_000.0), (5e-3,), quarter, env_preset="realtime",
                         penalty=float(g.split("_")[1]))
        elif g == "slow_arm":
            out += _grid(g, PAPER_ONSETS, (5e-3,), quarter, env_preset="paper", env={"max_angular_velocity": 3.5})
        elif g == "weak_arm":
            out += _grid(g, PAPER_ONSETS, (5e-3,), quarter, env_preset="paper", env={"torque_scale": 25.0})
    for c in out:
        c["name"] = _name(c)
    return out


def _name(c: Dict) -> str:
    from sra.analysis.io import format_beta, format_steps
    return f"{c['group']}: onset {format_steps(c['onset'])}, β={format_beta(c['entropy_coef'])}"


def learners(base, seeds, config, options=None):
    """The learner table for `sra.sweep.run` (config: the program's static Config, which encodes env values;
    options: {'groups': 'paper,unity'} picks groups)."""
    from sra import sweep
    groups = [g.strip() for g in str((options or {}).get("groups") or ",".join(GROUPS)).split(",") if g.strip()]
    return sweep.from_conditions(base, seeds, conditions(seeds, groups), config=config)


# ------------------------------------------------------------------------------------------------- split
KEEP_METRICS = ("return", "touches", "response_time", "distance_moved", "distance_to_optimal",
                "isi_distance_to_optimal", "episodes", "reward_per_step", "penalty_coef", "lesson", "policy_entropy",
                "approx_kl", "clip_fraction", "value_loss", "policy_loss")


def split(run_dir: str, out_root: str, prefix: str = "fidelity_", analyse: bool = True,
          metrics: Sequence[str] = KEEP_METRICS, hypotheses: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
    """One run directory per group under `out_root` (`<prefix><group>`): config.json with the group's
    conditions and learners, metrics.npz (compressed, the analysis' metrics), then REPORT.md and figures. The
    `map` group also holds the paper group's β = 5e-3 learners (its four paper onsets). hypotheses: group -> what
    it tests, for config.json (default this study's `HYPOTHESES`; sweeps.plasticity passes its own). Returns
    {group: dir}."""
    hypotheses = HYPOTHESES if hypotheses is None else hypotheses
    spec = json.load(open(os.path.join(run_dir, "config.json")))
    with np.load(os.path.join(run_dir, "metrics.npz")) as npz:
        arrays = {k: npz[k] for k in npz.files}
    conds = spec["conditions"]
    cond_of = arrays["condition"].astype(int)
    groups = []
    for c in conds:
        if c.get("group") not in groups:
            groups.append(c.get("group"))
    out = {}
    for g in groups:
        members = [i for i, c in enumerate(conds) if c.get("group") == g]
        if g == "map":
            members = [i for i, c in enumerate(conds) if c.get("group") == "paper" and c["entropy_coef"] == 5e-3] + members
        keep = np.flatnonzero(np.isin(cond_of, members))
        remap = {old: new for new, old in enumerate(members)}
        sub = {k: (v[keep] if v.ndim >= 1 and v.shape[0] == cond_of.shape[0] else v) for k, v in arrays.items()
               if k in metrics or k in ("learner_steps", "condition", "seed", "onset", "entropy_coef", "penalty")
               or k.startswith("env_")}
        sub["condition"] = np.asarray([remap[int(i)] for i in cond_of[keep]], np.int32)
        d = os.path.join(out_root, prefix + g)
        os.makedirs(d, exist_ok=True)
        sub_spec = dict(spec)
        sub_spec["conditions"] = [dict(conds[i], name=conds[i]["name"].split(": ", 1)[-1]) for i in members]
        sub_spec["group"] = g
        sub_spec["hypothesis"] = hypotheses.get(g, g)
        sub_spec.update(group_env(spec, sub, [conds[i] for i in members]))
        sub_spec["split_from"] = os.path.abspath(run_dir)
        learners_json = spec.get("learners", {})
        if learners_json:
            sub_spec["learners"] = _subset_learners(learners_json, keep, remap)
        json.dump(sub_spec, open(os.path.join(d, "config.json"), "w"), indent=1)
        np.savez_compressed(os.path.join(d, "metrics.npz"), **sub)
        for extra in ("train.log",):
            if os.path.exists(os.path.join(run_dir, extra)):
                shutil.copy(os.path.join(run_dir, extra), os.path.join(d, extra))
        if analyse:
            from sra import analysis
            analysis.analyse(d)
        out[g] = d
    return out


def group_env(spec: Dict, sub: Dict[str, np.ndarray], group_conds: Sequence[Dict]) -> Dict:
    """config.json keys for one group's directory: `env_values` = the program's static values (config.json of the
    whole run) overridden by the group's own learners' values (metrics.npz `env_<field>`, per learner: the traced
    fields are the only ones learners of one program can differ in), `env_preset` when its conditions share one,
    and `env_values_vary` naming any field its learners do not share (left at the static value)."""
    from sra.envs.reacher import decode_params
    values = dict(spec.get("env_values") or {})
    own, vary = {}, []
    for key, v in sub.items():
        if not key.startswith("env_"):
            continue
        u = np.unique(np.asarray(v, np.float64))
        if u.size == 1:
            own[key[4:]] = float(u[0])
        else:
            vary.append(key[4:])
    values.update(decode_params(own))
    out: Dict = {"env_values": values,
                 "env_values_source": "the program's static env values, overridden by this group's learners' own "
                                      "values (metrics.npz env_*)"}
    presets = {c.get("env_preset") for c in group_conds}
    if len(presets) == 1 and None not in presets:
        out["env_preset"] = presets.pop()
    if vary:
        out["env_values_vary"] = sorted(vary)
    return out


def _subset_learners(data: Dict, keep: np.ndarray, remap: Dict[int, int]) -> Dict:
    def pick(v):
        return [v[i] for i in keep] if isinstance(v, list) else v
    hyper = {k: ({f: pick(x) for f, x in v.items()} if isinstance(v, dict) else pick(v))
             for k, v in data["hyper"].items()}
    return {"conditions": [data["conditions"][old] for old in sorted(remap, key=remap.get)],
            "condition": [remap[data["condition"][i]] for i in keep], "seed": pick(data["seed"]), "hyper": hyper}


def analyse(run_dir: str) -> str:
    """Split the run into one directory per group beside it, each with its REPORT.md; returns the first report."""
    out = split(run_dir, os.path.dirname(os.path.abspath(run_dir)), prefix=os.path.basename(os.path.normpath(run_dir)) + "_")
    return os.path.join(next(iter(out.values())), "REPORT.md") if out else run_dir


from sra.study import Study, register  # noqa: E402  (after the functions the record names)

STUDY = register(Study(
    name="fidelity",
    description="the fidelity audit's hypotheses (docs/sequential_reacher.md: paper, unity, no carry-over, constant "
                "hand, onset gating, penalty economics, arm speed) and the fine onset map under the paper preset, x "
                "seeds, one program",
    preset="mlagents",  # the paper's learner
    steps=6_000_000,
    seeds=20,
    hyper={"penalty": 1e-3},
    config={"env": "sequential_reacher", "env_preset": "paper"},
    conditions=learners,
    options={"groups": f"comma list of groups (default all): {', '.join(GROUPS)}"},
    analyse=analyse,
    module="sweeps.fidelity",
))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sweeps.fidelity", description="Split a fidelity run into one "
                                 "run directory per group and write each REPORT.md.")
    ap.add_argument("run_dir")
    ap.add_argument("--out", default=None, help="where the group directories go (default: beside RUN_DIR)")
    ap.add_argument("--no-analysis", action="store_true")
    args = ap.parse_args(argv)
    out = split(args.run_dir, args.out or os.path.dirname(os.path.abspath(args.run_dir)),
                analyse=not args.no_analysis)
    for g, d in out.items():
        print(f"{g}: {d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
