"""Packaging: the conda environment pins the same versions as pyproject."""
import re
import tomllib

import yaml

from conftest import REPO


def test_conda_env_matches_pyproject():
    pins = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    env = yaml.safe_load((REPO / "envs" / "shearcell.yaml").read_text())
    pip = next(d["pip"] for d in env["dependencies"] if isinstance(d, dict))
    conda_pins = {p for p in pip if "==" in p}
    assert conda_pins == set(pins)
    for p in pins:
        assert re.fullmatch(r"[A-Za-z0-9_.\[\]-]+==[0-9][0-9A-Za-z.]*", p), p
