"""Reading a run directory: `config.json` plus `metrics.npz`, checked against the contract.

The contract (written by the training code, read here):
  config.json  {"steps": int, "summary_freq": int (default 50000),
                "conditions": [{"name": str, "onset": int, "entropy_coef": float, ...}, ...], ...}
  metrics.npz  learner_steps int [U]; condition int [L]; seed int [L]; onset float [L]; entropy float [L];
               per-update metrics float [L, U] (EPISODE_METRICS and `episodes` are required, others optional);
               other [L] arrays (e.g. `penalty`) are kept as per-learner extras.
Runs written before 2026-12-15 call entropy_coef "entropy" (both files); they load unchanged.
A condition without "onset" or "entropy_coef" in config.json (a sweep that did not vary it) takes the value
its learners carry in metrics.npz.

Anything that breaks the contract raises `RunFormatError`, naming the file and the value it expected.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import numpy as np

DEFAULT_SUMMARY_FREQ = 50_000

# Metrics averaged over the episodes that finished in an update (weighted by `episodes` when binned).
EPISODE_METRICS = (
    "return",
    "touches",
    "response_time",
    "distance_moved",
    "distance_to_optimal",
    "isi_distance_to_optimal",
)
REQUIRED_KEYS = ("learner_steps", "condition", "seed", "onset", "entropy_coef", "episodes") + EPISODE_METRICS
PER_LEARNER_KEYS = ("condition", "seed", "onset", "entropy_coef")

METRIC_LABELS = {
    "return": "cumulative reward per episode",
    "touches": "touches per episode",
    "response_time": "response time (decisions)",
    "distance_moved": "distance moved per decision",
    "distance_to_optimal": "distance to optimal position",
    "isi_distance_to_optimal": "distance to optimal position during the ISI",
    "episodes": "episodes completed",
}


class AnalysisError(Exception):
    """Bad input to the analysis: the message names the value and what would be valid."""


class RunFormatError(AnalysisError):
    """A run directory that does not follow the contract in this module's docstring."""


class UnknownMetricError(AnalysisError, KeyError):
    """A metric name that the run does not contain."""

    def __str__(self) -> str:  # KeyError would wrap the message in quotes
        return str(self.args[0])


def format_steps(steps: float) -> str:
    """400000 -> '400K', 2e6 -> '2M', 1.5e6 -> '1.5M', 0 -> '0'."""
    steps = float(steps)
    if steps == 0:
        return "0"
    for scale, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "K")):
        if abs(steps) >= scale:
            return f"{steps / scale:.4g}{suffix}"
    return f"{steps:.4g}"


def format_beta(beta: float) -> str:
    """5e-3 -> '5e-3', 0 -> '0', 0.01 -> '1e-2'."""
    if beta == 0:
        return "0"
    mantissa, exponent = f"{beta:.2e}".split("e")
    return f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)}"


@dataclass(frozen=True, eq=False)
class Condition:
    """One experimental condition and the learners that ran it."""

    index: int
    name: str
    onset: float
    entropy_coef: float
    learners: np.ndarray  # [n] indices into the learner axis
    label: str = ""  # "onset 400K, β=5e-3", plus the name where two conditions share onset and β


@dataclass(frozen=True, eq=False)
class Run:
    """A loaded run directory. Metric arrays are [L, U]: learners × PPO updates."""

    path: Path
    config: Mapping
    learner_steps: np.ndarray  # [U]
    condition: np.ndarray  # [L]
    seed: np.ndarray  # [L]
    onset: np.ndarray  # [L]
    entropy_coef: np.ndarray  # [L]
    metrics: Mapping[str, np.ndarray] = field(repr=False)  # name -> [L, U]
    conditions: tuple[Condition, ...] = ()  # only those with at least one learner, ordered by (β, onset)
    learner_extras: Mapping[str, np.ndarray] = field(default_factory=dict, repr=False)  # name -> [L]

    @property
    def n_learners(self) -> int:
        return int(self.condition.shape[0])

    @property
    def n_updates(self) -> int:
        return int(self.learner_steps.shape[0])

    @property
    def steps_planned(self) -> int:
        return int(self.config["steps"])

    @property
    def steps_reached(self) -> int:
        return int(self.learner_steps[-1]) if self.n_updates else 0

    @property
    def partial(self) -> bool:
        """True when training stopped before the planned budget."""
        return self.steps_reached < self.steps_planned

    @property
    def summary_freq(self) -> int:
        return int(self.config.get("summary_freq", DEFAULT_SUMMARY_FREQ))

    def metric(self, name: str) -> np.ndarray:
        """[L, U] values of one metric; `UnknownMetricError` lists the valid names."""
        if name not in self.metrics:
            raise UnknownMetricError(
                f"unknown metric {name!r} in {self.path / 'metrics.npz'}; available: {', '.join(sorted(self.metrics))}"
            )
        return self.metrics[name]

    def entropies(self) -> list[float]:
        return sorted({c.entropy_coef for c in self.conditions})

    def conditions_with_entropy(self, beta: float) -> list[Condition]:
        return [c for c in self.conditions if np.isclose(c.entropy_coef, beta, rtol=1e-5, atol=0)]


def _read_config(path: Path) -> dict:
    config_path = path / "config.json"
    if not config_path.is_file():
        raise RunFormatError(f"missing {config_path}: expected a JSON object with 'steps' and 'conditions'")
    try:
        config = json.loads(config_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise RunFormatError(f"{config_path} is not valid JSON ({err})") from None
    if not isinstance(config, dict):
        raise RunFormatError(f"{config_path}: expected a JSON object, got {type(config).__name__}")
    for key, kind in (("steps", (int, float)), ("conditions", list)):
        if not isinstance(config.get(key), kind):
            raise RunFormatError(f"{config_path}: key {key!r} must be {kind}, got {config.get(key)!r}")
    for i, cond in enumerate(config["conditions"]):
        if not isinstance(cond, dict):
            raise RunFormatError(f"{config_path}: conditions[{i}] must be an object (name, onset, entropy), got {cond!r}")
    freq = config.get("summary_freq", DEFAULT_SUMMARY_FREQ)
    if not isinstance(freq, (int, float)) or freq <= 0:
        raise RunFormatError(f"{config_path}: 'summary_freq' must be a positive number of steps, got {freq!r}")
    return config


def _read_metrics(path: Path) -> dict[str, np.ndarray]:
    npz_path = path / "metrics.npz"
    if not npz_path.is_file():
        raise RunFormatError(f"missing {npz_path}: expected an .npz with keys {', '.join(REQUIRED_KEYS)}")
    if not zipfile.is_zipfile(npz_path):
        raise RunFormatError(f"{npz_path} is not an .npz archive (not a zip file): expected numpy.savez output")
    try:
        with np.load(npz_path, allow_pickle=False) as npz:
            arrays = {key: np.asarray(npz[key]) for key in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, zlib.error) as err:
        raise RunFormatError(f"{npz_path} is not a readable .npz file ({type(err).__name__}: {err})") from None
    if "entropy" in arrays and arrays["entropy"].ndim == 1:  # the learner table's name before 2026-12-15,
        if "entropy_coef" in arrays:  # when the per-update schedule value was called entropy_coef
            arrays["entropy_coef_now"] = arrays.pop("entropy_coef")
        arrays["entropy_coef"] = arrays.pop("entropy")
    missing = [key for key in REQUIRED_KEYS if key not in arrays]
    if missing:
        raise RunFormatError(f"{npz_path} lacks required key(s) {', '.join(missing)}; found {', '.join(sorted(arrays))}")
    return arrays


def _check_shapes(npz_path: Path, arrays: dict[str, np.ndarray]) -> None:
    steps = arrays["learner_steps"]
    if steps.ndim != 1 or steps.size == 0:
        raise RunFormatError(f"{npz_path}: 'learner_steps' must be a non-empty 1-D array [U], got shape {steps.shape}")
    if np.any(np.diff(steps) <= 0):
        raise RunFormatError(f"{npz_path}: 'learner_steps' must be strictly increasing")
    n_updates = steps.shape[0]
    n_learners = arrays["condition"].shape[0] if arrays["condition"].ndim == 1 else -1
    for key in PER_LEARNER_KEYS:
        if arrays[key].shape != (n_learners,):
            raise RunFormatError(f"{npz_path}: {key!r} must have shape [L]={n_learners}, got {arrays[key].shape}")
    for key in REQUIRED_KEYS:
        if key in PER_LEARNER_KEYS or key == "learner_steps":
            continue
        if arrays[key].shape != (n_learners, n_updates):
            raise RunFormatError(
                f"{npz_path}: metric {key!r} must have shape [L, U]=({n_learners}, {n_updates}), got {arrays[key].shape}"
            )
    for key, value in arrays.items():
        if not np.issubdtype(value.dtype, np.number):
            raise RunFormatError(f"{npz_path}: {key!r} must be numeric, got dtype {value.dtype}")


def _condition_value(config_path: Path, cond: dict, i: int, key: str, per_learner: np.ndarray) -> float:
    """The condition's onset or entropy: from config.json, else the one value its learners carry."""
    if key in cond:
        expected = float(cond[key])
        if not np.allclose(per_learner, expected, rtol=1e-5, atol=0):
            raise RunFormatError(
                f"metrics.npz {key!r} of condition {i} ({np.unique(per_learner)}) disagrees with {config_path} ({expected})"
            )
        return expected
    values = np.unique(per_learner)
    if values.size != 1:
        raise RunFormatError(f"condition {i} of {config_path} has no {key!r} and its learners carry several: {values}")
    return float(values[0])


def _conditions(config_path: Path, config: dict, arrays: dict[str, np.ndarray]) -> tuple[Condition, ...]:
    index = arrays["condition"].astype(int)
    n_cond = len(config["conditions"])
    bad = index[(index < 0) | (index >= n_cond)]
    if bad.size:
        raise RunFormatError(
            f"{config_path.parent / 'metrics.npz'}: 'condition' value {int(bad[0])} is not an index into the "
            f"{n_cond} conditions of {config_path}"
        )
    out = []
    for i, cond in enumerate(config["conditions"]):
        if "entropy" in cond and "entropy_coef" not in cond:  # the name before 2026-12-15
            cond = dict(cond, entropy_coef=cond["entropy"])
        learners = np.flatnonzero(index == i)
        if learners.size == 0:
            continue
        onset = _condition_value(config_path, cond, i, "onset", arrays["onset"][learners])
        beta = _condition_value(config_path, cond, i, "entropy_coef", arrays["entropy_coef"][learners])
        out.append(Condition(i, str(cond.get("name", f"condition {i}")), onset, beta, learners))
    labels = [f"onset {format_steps(c.onset)}, β={format_beta(c.entropy_coef)}" for c in out]
    out = [
        replace(c, label=label if labels.count(label) == 1 else f"{label} ({c.name})")
        for c, label in zip(out, labels)
    ]
    return tuple(sorted(out, key=lambda c: (c.entropy_coef, c.onset, c.index)))


def load_run(run_dir: str | Path) -> Run:
    """Load and validate a run directory (see the module docstring for the contract)."""
    path = Path(run_dir)
    if not path.is_dir():
        raise RunFormatError(f"run directory {path} does not exist (expected a directory with config.json and metrics.npz)")
    config = _read_config(path)
    arrays = _read_metrics(path)
    _check_shapes(path / "metrics.npz", arrays)
    conditions = _conditions(path / "config.json", config, arrays)
    if not conditions:
        raise RunFormatError(f"{path}: no learners in any condition")
    per_learner = {key: arrays.pop(key) for key in PER_LEARNER_KEYS}
    learner_steps = arrays.pop("learner_steps").astype(np.int64)
    shape = (len(per_learner["condition"]), len(learner_steps))
    metrics = {key: value.astype(np.float64) for key, value in arrays.items() if value.shape == shape}
    extras = {key: value for key, value in arrays.items() if value.shape == shape[:1]}
    return Run(
        path=path,
        config=config,
        learner_steps=learner_steps,
        condition=per_learner["condition"].astype(int),
        seed=per_learner["seed"].astype(int),
        onset=per_learner["onset"].astype(float),
        entropy_coef=per_learner["entropy_coef"].astype(float),
        metrics=metrics,
        conditions=conditions,
        learner_extras=extras,
    )


# ------------------------------------------------------------------------------------------------ env values
ENV_SHOWN = ("isi", "move_penalty_per", "isi_carry_over", "hand_obs", "torque_scale", "max_angular_velocity",
             "episode_length")
"""The env fields a report shows (the ones the fidelity audit's hypotheses vary (docs/sequential_reacher.md), and the episode length)."""


def static_env_values(config: Mapping) -> tuple[dict | None, str]:
    """(values, label) the run's program ran with: config.json's `env_values`, else what its (possibly legacy)
    preset means, with a label saying so; (None, why) when neither can be read (a synthetic or foreign run)."""
    values = config.get("env_values")
    if values is not None:
        return dict(values), ""
    if not isinstance(config.get("config"), dict):
        return None, "not recorded"
    try:
        from sra.config import Config
        cfg = Config.from_json(config["config"])
        values = cfg.env_values()
    except Exception as e:  # a foreign config: say so instead of failing the report
        return None, f"unknown ({type(e).__name__})"
    label = f"preset `{cfg.env_preset}`{' + ' + str(dict(cfg.env_overrides)) if cfg.env_overrides else ''} "
    if "presets_version" not in config["config"]:
        label += f"(written as `{config['config'].get('env_preset')}` before the presets were renamed) "
    return dict(values), label


def _decode(values: dict) -> dict:
    """Per-learner env numbers (metrics.npz `env_*`, the env's traced encoding) -> config values."""
    try:
        from sra.envs.reacher import decode_params
        return decode_params(values)
    except Exception:  # not the reacher's fields, or sra's envs unavailable: keep the numbers
        return {k: float(v) for k, v in values.items()}


def learner_env(run: Run) -> dict[str, np.ndarray]:
    """field -> [L] each learner's own env value (metrics.npz `env_<field>`, written by sweeps that vary env fields
    per learner), still encoded as numbers; empty for runs that did not record them."""
    return {k.removeprefix("env_"): np.asarray(v) for k, v in run.learner_extras.items() if k.startswith("env_")}


def condition_env(run: Run) -> dict[int, dict]:
    """condition index -> the env values its learners ran with: the program's static values, overridden by the
    learners' own `env_*` values (which win: they are what each learner ran). {} per condition when nothing is
    recorded."""
    static, _ = static_env_values(run.config)
    per_learner = learner_env(run)
    out = {}
    for c in run.conditions:
        values = dict(static or {})
        own = {}
        for name, v in per_learner.items():
            u = np.unique(v[c.learners])
            if u.size == 1:
                own[name] = float(u[0])
        values.update(_decode(own))
        out[c.index] = values
    return out


def env_mismatch(run: Run) -> list[str]:
    """Fields where config.json's `env_values` disagree with what every learner of the run ran (metrics.npz
    `env_*`): '<field> <config value> (config.json) vs <learners' value>'. A split multi-group run once wrote the
    first group's values for every group."""
    static = run.config.get("env_values")
    if not static:
        return []
    out = []
    for name, v in learner_env(run).items():
        u = np.unique(v)
        if u.size != 1 or name not in static:
            continue
        own = _decode({name: float(u[0])})[name]
        if own != static[name]:
            out.append(f"{name} {static[name]} (config.json) vs {own} (the learners')")
    return out


def describe_env(values: Mapping) -> str:
    """'ISI 833 physics steps, constant hand observation' (the two readings the fidelity audit turns on); '' if unknown."""
    parts = []
    if "isi" in values:
        parts.append(f"ISI {values['isi']} physics steps")
    if "hand_obs" in values:
        parts.append(f"{values['hand_obs']} hand observation")
    return ", ".join(parts)


def env_title(run: Run, per_condition: Mapping[int, dict] | None = None) -> str:
    """The run's ISI and hand reading for figure titles; 'by condition' where its conditions differ."""
    per_condition = condition_env(run) if per_condition is None else per_condition
    texts = sorted({describe_env(v) for v in per_condition.values()})
    if texts == [""] or not texts:
        return "env values not recorded"
    if len(texts) == 1:
        return texts[0]
    isis = sorted({v.get("isi") for v in per_condition.values() if "isi" in v})
    hands = sorted({str(v.get("hand_obs")) for v in per_condition.values() if "hand_obs" in v})
    return f"ISI {' / '.join(map(str, isis))} physics steps, {' / '.join(hands)} hand observation (by condition)"


# ------------------------------------------------------------------------------------------ coinciding conditions
RECORDED_ONLY = "recorded as one program in config.json when the run was made"


def coinciding_conditions(config: Mapping) -> tuple[tuple[tuple[str, ...], str], ...]:
    """((condition names, why), ...): groups of conditions that are one program under the run's budget (e.g. onsets
    after its last decision), so that comparing two of a group tests only seed noise. config.json's
    `coinciding_conditions` (written by sweeps since issue 26), else worked out from its `config` and `learners`
    as the sweep does (`sra.sweep.coinciding_conditions`: builds the env, compiles nothing); () when neither can
    be read (a synthetic or foreign run, an old layout). The reason is `sra.sweep.describe_coincidences`'s."""
    recorded = config.get("coinciding_conditions")
    if recorded is not None and not recorded:
        return ()
    groups = [[str(n) for n in g] for g in recorded or []]
    text = ""
    if isinstance(config.get("config"), dict) and isinstance(config.get("learners"), dict):
        try:
            from sra import sweep
            from sra.config import Config
            cfg, learners = Config.from_json(config["config"]), sweep.Learners.from_json(config["learners"])
            if recorded is None:
                groups = sweep.coinciding_conditions(cfg, learners)
            text = sweep.describe_coincidences(cfg, learners) if groups else ""
        except Exception:  # an old or foreign layout: what was recorded (nothing, before issue 26) stands
            text = ""
    out = []
    for names in groups:
        prefix = "  " + ", ".join(repr(x) for x in names) + ": "  # describe_coincidences' line for this group
        why = next((line[len(prefix):] for line in text.splitlines() if line.startswith(prefix)), RECORDED_ONLY)
        out.append((tuple(names), why))
    return tuple(out)
