"""The learner table of a run: one row per learner (its condition, seed and traced hyperparameters), built as a
product grid (`grid`) or from a list of conditions (`from_conditions`), named (`condition_name`), and checked for
conditions that the run's budget makes one program (`coinciding_conditions`). `sra.sweep` runs such a table."""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any, Dict, List, Optional, Sequence, Tuple

import jax
import jax.numpy as jnp
import numpy as np

from sra.config import HYPER_ALIASES, Config, Hyper, fmt_steps, scalar_fields  # noqa: F401  (fmt_steps: re-exported)
from sra import curricula, envs


LEARNER_COLUMNS = ("entropy_coef",)
"""The learner's traced fields `Learners.table` always holds (beside each curriculum's `columns`)."""


@dataclasses.dataclass
class Learners:
    """The learner table: row i is learner i."""

    conditions: List[Dict[str, Any]]  # one dict per condition: name + the Hyper fields it sets
    condition: np.ndarray              # [L] int index into conditions
    seed: np.ndarray                   # [L] int
    hyper: Hyper                       # leaves [L]

    @property
    def size(self) -> int:
        return int(self.seed.shape[0])

    def keys(self) -> jax.Array:
        return jax.vmap(jax.random.PRNGKey)(jnp.asarray(self.seed, jnp.uint32))

    def table(self) -> Dict[str, np.ndarray]:
        from sra.curricula import CURRICULA
        h = jax.device_get(self.hyper)
        out = {"condition": self.condition.astype(np.int32), "seed": self.seed.astype(np.int32)}
        for name in sum((tuple(c.columns) for c in CURRICULA), LEARNER_COLUMNS):
            out[name] = np.asarray(getattr(h, name), np.float64)
        out.update({f"env_{k}": np.broadcast_to(np.asarray(v, np.float64), (self.size,)).copy()
                    for k, v in h.env.items()})
        return out

    def to_json(self) -> Dict[str, Any]:
        return {"conditions": self.conditions, "condition": self.condition.tolist(), "seed": self.seed.tolist(),
                "hyper": self.hyper.to_json()}

    @classmethod
    def from_json(cls, data: Dict[str, Any]) -> "Learners":
        n = len(data["seed"])
        hyper = {HYPER_ALIASES.get(k, k): v for k, v in data["hyper"].items()}
        env = {k: jnp.asarray(v, jnp.float32) for k, v in dict(hyper.pop("env", None) or {}).items()}
        values = {k: jnp.asarray(v, jnp.float32) for k, v in hyper.items()}
        # Runs written before a Hyper field existed get its default for every learner.
        default = Hyper.create()
        for name in scalar_fields():
            if name not in values:
                values[name] = jnp.full((n,), getattr(default, name), jnp.float32)
        return cls(data["conditions"], np.asarray(data["condition"], np.int32), np.asarray(data["seed"], np.int64),
                   Hyper.create(env=env, **values))


def condition_name(values: Dict[str, Any]) -> str:
    from sra.curricula import CURRICULA
    named = {k: f for c in CURRICULA for k, f in getattr(c, "names", {}).items()}
    parts = []
    for k, v in values.items():
        if k in named:
            parts.append(named[k](v))
        elif k == "entropy_coef":
            parts.append(f"β={v:g}")
        elif k == "env" and isinstance(v, dict):
            parts.extend(f"{f}={x:g}" if isinstance(x, (int, float)) and not isinstance(x, bool) else f"{f}={x}"
                         for f, x in v.items())
        elif k == "env_preset":
            parts.append(f"env {v}")
        else:
            parts.append(f"{k}={v:g}")
    return ", ".join(parts) or "default"


ENV_AXIS = "env."
"""Grid axes named `env.<field>` vary a traced env field (values as `encode_params` gives them)."""


def _set(base: Hyper, values: Dict[str, float]) -> Hyper:
    """`base` with Hyper fields and `env.<field>` entries of `values` replaced."""
    env = dict(base.env)
    plain = {}
    for k, v in values.items():
        if k.startswith(ENV_AXIS):
            env[k[len(ENV_AXIS):]] = jnp.float32(v)
        else:
            plain[k] = jnp.float32(v)
    return base.replace(env=env, **plain)


def grid(base: Hyper, seeds: Sequence[int], **axes: Sequence[float]) -> Learners:
    """All combinations of `axes` (Hyper field -> values) × `seeds`, condition-major."""
    axes = {HYPER_ALIASES.get(k, k): v for k, v in axes.items()}
    names = set(scalar_fields())
    unknown = sorted(k for k in set(axes) - names if not k.startswith(ENV_AXIS))
    if unknown:
        raise ValueError(f"unknown Hyper field(s) {unknown} in the sweep grid; valid: {sorted(names)} or "
                         f"'{ENV_AXIS}<field>' for a traced env field")
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("a sweep needs at least one seed")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct, got {seeds}")
    keys = list(axes)
    combos = list(itertools.product(*[list(axes[k]) for k in keys])) or [()]
    conditions, hypers, cond_idx, seed_col = [], [], [], []
    for ci, combo in enumerate(combos):
        values = {k: float(v) for k, v in zip(keys, combo)}
        conditions.append({"name": condition_name(values), **values})
        for s in seeds:
            hypers.append(_set(base, values))
            cond_idx.append(ci)
            seed_col.append(s)
    stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *hypers)
    return Learners(conditions, np.asarray(cond_idx, np.int32), np.asarray(seed_col, np.int64), stacked)



def from_conditions(base: Hyper, seeds: Sequence[int], conditions: Sequence[Dict[str, Any]],
                    config: Optional[Config] = None) -> Learners:
    """Conditions that are not a product of axes: each a dict with a `name` and the Hyper fields it sets,
    × seeds (or the condition's own `seeds`), condition-major. A `group` key is kept as a label (a study's
    hypothesis), not a Hyper field.

    A condition may also set traced env fields: `env_preset` (the traced fields of that env preset) and/or
    `env` ({field: value}, config values such as 'constant' allowed); that needs `config` (the program's static
    config: its env encodes the values, and fills the fields a condition leaves out, so every learner carries
    the same keys). A preset whose static fields differ from the program's is an error naming them."""
    env_values = [_condition_env(config, c) for c in conditions]
    keys = sorted(set().union(*env_values)) if env_values else []
    if keys:
        defaults = env_defaults(config)
        base = base.replace(env={**{k: jnp.float32(defaults[k]) for k in keys},
                                 **{k: v for k, v in base.env.items()}})
    parts = []
    for c, env in zip(conditions, env_values):
        values = {HYPER_ALIASES.get(k, k): v for k, v in c.items()
                  if k not in ("name", "env", "env_preset", "seeds", "group")}
        values.update({ENV_AXIS + k: v for k, v in env.items()})
        part = grid(_set(base, values) if values else base, c.get("seeds", seeds))
        record = {k: v for k, v in c.items() if k not in ("name", "seeds")}
        part.conditions[0] = {"name": c.get("name") or condition_name(record), **record}
        parts.append(part)
    return Learners([p.conditions[0] for p in parts],
                    np.concatenate([np.full(p.size, i, np.int32) for i, p in enumerate(parts)]),
                    np.concatenate([p.seed for p in parts]),
                    jax.tree.map(lambda *xs: jnp.concatenate(xs), *[p.hyper for p in parts]))


def env_defaults(config: Config) -> Dict[str, float]:
    """The static env config's values of the env's traced fields, encoded ({} for an env without any)."""
    if config is None:
        raise ValueError("conditions that set env fields need the program's Config (from_conditions(..., config=))")
    env = envs.spec(config).env
    return {k: float(v) for k, v in getattr(env, "default_params", dict)().items()}


def _condition_env(config: Optional[Config], condition: Dict[str, Any]) -> Dict[str, float]:
    """The traced env values a condition sets (`env_preset`, then `env`), encoded."""
    preset_name, fields = condition.get("env_preset"), dict(condition.get("env") or {})
    if preset_name is None and not fields:
        return {}
    if config is None:
        raise ValueError(f"condition {condition.get('name')!r} sets env fields: from_conditions needs config=")
    env = envs.spec(config).env
    traced = tuple(getattr(env, "traced_params", ()))
    if not traced:
        raise ValueError(f"env {config.env!r} has no fields that can vary per learner; condition "
                         f"{condition.get('name')!r} sets {sorted(fields) or preset_name}")
    values = {}
    if preset_name is not None:
        mine = envs.make_config(config.env, config.env_preset, **config.env_kwargs())
        theirs = envs.make_config(config.env, preset_name, **config.env_kwargs())
        static = [f.name for f in dataclasses.fields(mine) if f.name not in traced
                  and getattr(mine, f.name) != getattr(theirs, f.name)]
        if static:
            raise ValueError(f"env preset {preset_name!r} of condition {condition.get('name')!r} differs from the "
                             f"program's static env in {', '.join(static)}, which cannot vary per learner")
        values.update({k: getattr(theirs, k) for k in traced})
    values.update(fields)
    return env.encode_params(values)


# ------------------------------------------------------------------------------------- coinciding conditions
def coinciding_conditions(config: Config, learners: Learners) -> List[List[str]]:
    """Groups (of two or more condition names, in table order) whose learners run the same program under this
    budget, so that a difference between them can only be seed noise. Each curriculum says what its traced fields
    do under the budget (`effective`: e.g. onsets that fall after the run's last decision, so the movement penalty
    never starts; onsets that start it at the same decision; any onset with penalty 0), and the fields of a
    curriculum that does not apply to the run change nothing. Conditions differing in any other traced value are
    never grouped. `describe_coincidences` says why; `run` records the groups in config.json
    (`coinciding_conditions`)."""
    return [names for names, _ in coincidences(config, learners)]


def describe_coincidences(config: Config, learners: Learners) -> str:
    """'' when no conditions coincide, else a warning naming each group and why (printed at a run's start)."""
    found = coincidences(config, learners)
    if not found:
        return ""
    n = sum(len(names) for names, _ in found)
    lines = [f"warning: {n} of {len(learners.conditions)} conditions coincide under this budget "
             f"({config.num_updates * config.buffer_size:,} learner steps per learner): each group below is one "
             "program, so comparing its conditions tests nothing (only seeds differ)"]
    lines += [f"  {', '.join(repr(x) for x in names)}: {why}" for names, why in found]
    return "\n".join(lines)


def coincidences(config: Config, learners: Learners) -> List[Tuple[List[str], str]]:
    """[(condition names, why)] of `coinciding_conditions`."""
    from sra.curricula import CURRICULA
    h = jax.device_get(learners.hyper)
    active = {c.name for c in curricula.active(config)}
    groups: Dict[tuple, List[int]] = {}
    for ci in range(len(learners.conditions)):
        rows = np.flatnonzero(learners.condition == ci)
        if not rows.size:
            continue
        i = int(rows[0])
        values = {k: float(np.asarray(getattr(h, k))[i]) for k in scalar_fields()}
        values.update({ENV_AXIS + k: float(np.asarray(v)[i]) for k, v in h.env.items()})
        for cls in CURRICULA:
            own = {k: values.pop(k) for k in cls.fields}
            if cls.name in active:
                values.update({f"{cls.name}:{k}": v for k, v in cls.effective(own, config).items()})
        groups.setdefault(tuple(sorted(values.items(), key=lambda kv: kv[0])), []).append(ci)
    out = []
    for members in (m for m in groups.values() if len(m) > 1):
        names = [str(learners.conditions[c]["name"]) for c in members]
        rows = [int(np.flatnonzero(learners.condition == c)[0]) for c in members]
        why = None
        for cls in CURRICULA:
            raw = {k: sorted({float(np.asarray(getattr(h, k))[r]) for r in rows}) for k in cls.fields}
            if cls.name not in active and any(len(v) > 1 for v in raw.values()):
                why = cls.why_inactive(config)
            elif cls.name in active:
                why = cls.why_same(raw, config)
            if why:
                break
        out.append((names, why or "identical traced values"))
    return out
