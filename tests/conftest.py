"""Shared helpers: small scenes and real LAMMPS runs, cached per session where they are reused."""
from __future__ import annotations

import copy
import os
import sys
from pathlib import Path

import pytest
import yaml

from shearcell.run import run_scene
from shearcell.scene import Scene

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
# the console scripts (shearcell, lmp, mpirun, snakemake) live beside this Python
os.environ["PATH"] = f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}"

SMALL = {
    "dimension": 2,
    "N": 200,
    "seed": 7,
    "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
    "loading": {"protocol": "pressure", "I": 0.1},
    "strain": {"compression": 15, "preparation": 0.5, "transient": 0.2, "sampling": 0.5},
    "output": {"timeseries_every": 0.01, "grains_every": 0.1, "contacts_every": 0.1},
    "observables": [],
}


#: a sweep config of two tiny runs (I = 0.1 and 0.3), for the workflow tests
TINY = {
    "results": "out",
    "defaults": {
        "dimension": 2, "N": 100,
        "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
        "loading": {"protocol": "pressure"},
        "strain": {"compression": 5, "preparation": 0.1, "transient": 0.1, "sampling": 0.3},
        "observables": [],
    },
    "sweeps": [{"name": "tiny", "product": {"loading.I": [0.1, 0.3]}}],
}


def snakemake_command(workdir: Path, configfile: str, *extra: str) -> tuple[list[str], dict]:
    """The project's Snakefile run in ``workdir`` on ``workdir/configfile`` with 2 local cores,
    and its environment (a cache of its own)."""
    env = dict(os.environ, XDG_CACHE_HOME=str(workdir / "cache"))
    return (["snakemake", "--snakefile", str(REPO / "Snakefile"), "--directory", str(workdir),
             "--configfile", str(workdir / configfile), "--cores", "2", *extra], env)


def run_reanalyse(workdir: Path, config: dict):
    """The re-analysis workflow (workflow/reanalyse.smk) on ``config``, written as
    ``workdir/cfg.yaml``, with 2 local cores, run to its end (stopped by SIGINT after 600 s)."""
    import subprocess
    (workdir / "cfg.yaml").write_text(yaml.safe_dump(config))
    env = dict(os.environ, XDG_CACHE_HOME=str(workdir / "cache"))
    return subprocess.run(["timeout", "-s", "INT", "600", "snakemake", "--snakefile", str(REPO / "workflow" / "reanalyse.smk"),
                           "--directory", str(workdir), "--configfile", str(workdir / "cfg.yaml"), "--cores", "2"],
                          capture_output=True, text=True, env=env)


def run_snakemake(workdir: Path, configfile: str, *extra: str):
    """:func:`snakemake_command`, run to its end (stopped by SIGINT after 600 s)."""
    import subprocess
    cmd, env = snakemake_command(workdir, configfile, *extra)
    return subprocess.run(["timeout", "-s", "INT", "600", *cmd], capture_output=True, text=True, env=env)


def scene_dict(**over) -> dict:
    """SMALL with nested overrides, e.g. scene_dict(contact={'mu_p': 0}, dimension=3).

    Sub-mappings are updated, except ``loading``, which is replaced whole.
    """
    d = copy.deepcopy(SMALL)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(d.get(k), dict) and k != "loading":
            d[k].update(v)
        else:
            d[k] = v
    return d


def write_scene(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="session")
def steady_run(tmp_path_factory):
    """A 2D pressure-controlled run long enough to check P_yy and the true shear rate."""
    scene = Scene.from_dict(scene_dict(
        N=400, loading={"protocol": "pressure", "I": 0.1},
        strain={"compression": 20, "preparation": 1, "transient": 0.5, "sampling": 3}))
    out = tmp_path_factory.mktemp("steady")
    meta = run_scene(scene, out)
    return out, meta
