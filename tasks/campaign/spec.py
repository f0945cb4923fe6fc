"""Campaign files: laws x generators (with parameter sweeps) x disturbance levels x seeds, strictly validated.

```toml
name = "field_study"                   # names the results table
laws = ["expansion_rate", "angular_width", "distance"]
seeds = 8                              # seeds seed_start .. seed_start + seeds - 1
seed_start = 0

[law_params.angular_width]             # optional, per law: like tasks.run --param
c5_variant = "arctan"

[[generators]]
kind = "random_field"                  # tasks/generators.py
label = "field"                        # optional (default: kind)
[generators.params]
density_per_km2 = [50.0, 100.0, 200.0] # a list sweeps: one case per value (cartesian product over lists)

[levels.nominal]                       # disturbance levels: overrides of scenario sections (default: one empty
[levels.low_authority.actuator]        # level "nominal"); any section a scenario file accepts
max_yaw_accel = 0.5
```

`expand(spec)` gives every episode's full configuration (a JSON-able dict) and `episode_id` its stable key: the first
16 hex digits of SHA-256 over the canonical JSON. Every law sees the same generated scenario for a seed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controllers.registry import get_law
from tasks.generators import generate, get_generator, make_params
from uav_mj.errors import ValidationError, unknown_key
from uav_mj.params import as_dict, from_mapping, integer, name, name_from_file, read_toml
from uav_mj.scenario import Scenario, scenario_from_dict

MAX_EPISODES = 1_000_000


@dataclass(frozen=True)
class GeneratorEntry:
    kind: str
    label: str
    sweep: tuple[tuple[str, tuple[Any, ...]], ...]  # (param, values); a scalar is a 1-value sweep


@dataclass(frozen=True)
class CampaignSpec:
    name: str
    laws: tuple[str, ...]
    law_params: dict[str, dict[str, Any]]  # law -> full params (defaults filled)
    generators: tuple[GeneratorEntry, ...]
    levels: dict[str, dict[str, dict[str, Any]]]  # level -> section -> key -> value
    seeds: tuple[int, ...]


def _table(where: str, value: object) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ValidationError(where, value, f"must be a table ([{where}])")
    return value


def _choice(where: str, value: object, lookup: Any) -> str:
    name(where, value)
    try:
        return lookup(value).name
    except ValidationError as exc:
        raise ValidationError(where, value, exc.allowed) from None


def _strict(where: str, data: dict[str, Any], allowed: set[str]) -> None:
    for key in data:
        if key not in allowed:
            raise unknown_key(where, key, allowed)


TOP_KEYS = {"name", "laws", "seeds", "seed_start", "law_params", "generators", "levels"}


def spec_from_dict(data: dict[str, Any]) -> CampaignSpec:
    _strict("", data, TOP_KEYS)
    campaign = name("name", data.get("name", "campaign"))
    laws_raw = data.get("laws", ["expansion_rate", "angular_width", "distance"])
    if not isinstance(laws_raw, list) or not laws_raw:
        raise ValidationError("laws", laws_raw, "must be a non-empty array of law names")
    laws = tuple(_choice(f"laws[{i}]", v, get_law) for i, v in enumerate(laws_raw))
    if len(set(laws)) != len(laws):
        raise ValidationError("laws", laws_raw, "must not repeat a law")
    n = integer("seeds", data.get("seeds", 8), 1)
    start = integer("seed_start", data.get("seed_start", 0), 0)

    overrides = _table("law_params", data.get("law_params", {}))
    law_params = {}
    for law_name in overrides:
        if law_name not in laws:
            raise ValidationError(f"law_params.{law_name}", law_name, "must be one of laws = " + ", ".join(laws))
    for law_name in laws:
        values = _table(f"law_params.{law_name}", overrides.get(law_name, {}))
        law_params[law_name] = as_dict(from_mapping(get_law(law_name).Params, values, f"law_params.{law_name}"))

    gens_raw = data.get("generators", [{"kind": "random_field"}])
    if not isinstance(gens_raw, list) or not gens_raw:
        raise ValidationError("generators", gens_raw, "must be a non-empty array of tables ([[generators]])")
    generators = []
    for i, g in enumerate(gens_raw):
        where = f"generators[{i}]"
        g = _table(where, g)
        _strict(where, g, {"kind", "label", "params"})
        if "kind" not in g:
            raise ValidationError(f"{where}.kind", None, "required: a generator kind")
        kind = _choice(f"{where}.kind", g["kind"], get_generator)
        label = name(f"{where}.label", g.get("label", kind))
        params = _table(f"{where}.params", g.get("params", {}))
        sweep = []
        for key, value in params.items():
            swept = value if isinstance(value, list) else [value]
            if not swept:
                raise ValidationError(f"{where}.params.{key}", value, "a sweep needs at least one value")
            if len({repr(v) for v in swept}) != len(swept):
                raise ValidationError(f"{where}.params.{key}", value, "a sweep must not repeat a value")
            sweep.append((key, tuple(swept)))
        entry = GeneratorEntry(kind, label, tuple(sweep))
        for combo in _combos(entry):  # every combination, checked whole (some rules span fields)
            make_params(kind, combo, f"{where}.params")
        generators.append(entry)
    labels = [g.label for g in generators]
    if len(set(labels)) != len(labels):
        raise ValidationError("generators", labels, "labels must be unique (set label = ...)")

    levels_raw = _table("levels", data.get("levels", {"nominal": {}}))
    if not levels_raw:
        raise ValidationError("levels", levels_raw, "must hold at least one level (an empty [levels.nominal])")
    levels = {}
    probe = generate("head_on", {}, 0)
    for level, sections in levels_raw.items():
        name(f"levels.{level}", level)
        sections = _table(f"levels.{level}", sections)
        for section, values in sections.items():
            _table(f"levels.{level}.{section}", values)
        try:
            apply_overrides(probe, sections, seed=0)
        except ValidationError as exc:
            raise ValidationError(f"levels.{level}.{exc.field}", exc.value, exc.allowed) from None
        levels[level] = sections
    total = len(laws) * n * len(levels) * sum(len(_combos(g)) for g in generators)
    if total > MAX_EPISODES:
        raise ValidationError("seeds", n, f"the campaign would have {total} episodes (limit {MAX_EPISODES})")
    return CampaignSpec(campaign, laws, law_params, tuple(generators), levels, tuple(range(start, start + n)))


def campaign_data(path: str | Path) -> dict[str, Any]:
    """A campaign file's table, its name filled in from the file name (`name_from_file`) when it sets none."""
    path = Path(path)
    data = read_toml(path, "campaign file")
    data.setdefault("name", name_from_file(path, "campaign"))
    return data


def load_spec(path: str | Path) -> CampaignSpec:
    try:
        return spec_from_dict(campaign_data(path))
    except ValidationError as exc:
        raise ValidationError(exc.field, exc.value, f"{exc.allowed} (in {path})") from None


def _combos(g: GeneratorEntry) -> list[dict[str, Any]]:
    keys = [k for k, _ in g.sweep]
    return [dict(zip(keys, values)) for values in itertools.product(*(v for _, v in g.sweep))]


# ------------------------------------------------------------------------------------------------- scenarios


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """The TOML-shaped dict of a scenario (None values dropped), so `scenario_from_dict` rebuilds it."""

    def clean(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items() if x is not None}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v

    return clean(dataclasses.asdict(s))


def apply_overrides(s: Scenario, sections: dict[str, dict[str, Any]], seed: int) -> Scenario:
    """A disturbance level applied to a generated scenario; the episode seed goes to the scenario when it has one."""
    data = scenario_to_dict(s)
    for section, values in sections.items():
        if section in ("name", "obstacles", "goal"):
            raise ValidationError(section, section, "a level may override only settings sections, not the geometry")
        base = data.get(section, {})
        if not isinstance(base, dict):
            raise ValidationError(section, values, "is not a settings section of a scenario")
        data[section] = {**base, **values}
    data["seed"] = seed
    return scenario_from_dict(data)


# ------------------------------------------------------------------------------------------------- episodes


def episode_id(config: dict[str, Any]) -> str:
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def expand(spec: CampaignSpec) -> list[dict[str, Any]]:
    """Every episode's full configuration, in a stable order: generator, case, level, seed, law."""
    out = []
    for g in spec.generators:
        for combo in _combos(g):
            full = as_dict(make_params(g.kind, combo))
            for level, sections in spec.levels.items():
                for seed in spec.seeds:
                    for law in spec.laws:
                        config = {
                            "generator": g.label,
                            "kind": g.kind,
                            "gen": full,
                            "swept": sorted(combo),
                            "level": level,
                            "overrides": sections,
                            "seed": seed,
                            "law": law,
                            "law_params": spec.law_params[law],
                        }
                        config["id"] = episode_id(config)
                        out.append(config)
    if len({c["id"] for c in out}) != len(out):
        raise ValidationError(
            "generators",
            [g.label for g in spec.generators],
            "a sweep repeats a value: two episodes would have the same configuration",
        )
    return out


def build_scenario(config: dict[str, Any]) -> Scenario:
    """The scenario of one episode: generated from (kind, params, seed) only, then the level's overrides."""
    s = generate(
        config["kind"],
        make_params(config["kind"], config["gen"]),
        config["seed"],
        name=f"{config['generator']}_{config['seed']}",
    )
    return apply_overrides(s, config["overrides"], config["seed"])
