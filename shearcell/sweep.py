"""Sweeps: expand ``config/config.yaml`` into named, validated scenes (one run directory each).

Config layout (``config/config.schema.yaml``)::

    defaults:  {partial scene merged under every scene}
    sweeps:
      - name: demo
        scene: {partial scene}
        product: {loading.I: [0.02, 0.1], contact.e: [0.5, 0.9]}   # dotted keys
    scenes:
      - {name: ..., partial scene}

A product run is named ``<sweep>-<key><value>[-<key><value>...]`` with the keys' last
components in the order given, e.g. ``demo-I0.02-e0.5``: stable as long as the config is.
"""
from __future__ import annotations

import copy
import itertools

from .scene import Scene, SceneError, validate


def deep_merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _set_dotted(d: dict, key: str, value) -> None:
    parts = key.split(".")
    for p in parts[:-1]:
        d = d.setdefault(p, {})
    d[parts[-1]] = value


def format_value(v) -> str:
    """A parameter value as it appears in a run name: 0.02 -> '0.02', 1e5 -> '1e05'."""
    s = format(v, "g") if isinstance(v, float) else str(v)
    return s.replace("e+", "e")


def run_name(sweep: str, combo: list[tuple[str, object]]) -> str:
    return "-".join([sweep] + [f"{k.split('.')[-1]}{format_value(v)}" for k, v in combo])


def expand_config(config: dict, source: str = "config.yaml") -> dict[str, Scene]:
    """All scenes of a config by run name, each validated; duplicate names are an error."""
    validate(config, source, "config")
    defaults = config.get("defaults", {})
    scenes: dict[str, Scene] = {}

    def add(name: str, data: dict, where: str) -> None:
        if name in scenes:
            raise SceneError(f"{source}: run name {name!r} appears twice ({where})")
        data = dict(data, name=name)
        scenes[name] = Scene.from_dict(data, f"{source}: {where} (run {name!r})")

    for sw in config.get("sweeps", []):
        base = deep_merge(defaults, sw.get("scene", {}))
        product = sw.get("product", {})
        keys = list(product)
        for values in itertools.product(*(product[k] for k in keys)):
            combo = list(zip(keys, values))
            data = copy.deepcopy(base)
            for k, v in combo:
                _set_dotted(data, k, v)
            add(run_name(sw["name"], combo), data, f"sweep {sw['name']!r}")
    for i, sc in enumerate(config.get("scenes", [])):
        data = deep_merge(defaults, sc)
        if "name" not in data:
            raise SceneError(f"{source}: scenes[{i}]: missing field 'name'")
        add(data["name"], data, f"scenes[{i}]")
    if not scenes:
        raise SceneError(f"{source}: no runs: give 'sweeps' or 'scenes'")
    ref = config.get("reference")
    if ref is not None:
        if ref not in scenes:
            raise SceneError(f"{source}: reference run {ref!r} is not one of the runs ({', '.join(scenes)})")
        if "correlations" not in scenes[ref].observables:
            raise SceneError(f"{source}: reference run {ref!r} must ask for the 'correlations' observable")
    return scenes
