"""One loader for every config: Snakemake's config path and `shearcell sweep/plan` read the same
numbers (``kappa: 1e4`` is a number, which YAML 1.1 reads as a string) and refuse the same files."""
import subprocess
import sys

import pytest

from shearcell.scene import SceneError, load_config
from shearcell.sweep import expand_config

from conftest import REPO, run_snakemake

CONFIG = """\
results: out
defaults:
  dimension: 2
  N: 200
  seed: 3
  contact: {kappa: 1e4, e: 0.5, mu_p: 5e-1}
  loading: {protocol: pressure, I: 1e-1}
  strain: {compression: 5, preparation: 0.1, transient: 0.0, sampling: 0.2}
  output: {timeseries_every: 1e-2, grains_every: 5e-2, contacts_every: 5e-2}
  observables: [rheology]
sweeps:
  - name: s
    product: {loading.I: [1e-1, 2e-1]}
"""


def test_exponent_numbers_are_numbers_in_every_reader(tmp_path):
    (tmp_path / "c.yaml").write_text(CONFIG)
    cfg = load_config(tmp_path / "c.yaml")
    assert cfg["defaults"]["contact"]["kappa"] == 1.0e4 and isinstance(cfg["defaults"]["contact"]["kappa"], float)
    runs = expand_config(cfg, "c.yaml")
    assert sorted(runs) == ["s-I0.1", "s-I0.2"]
    # shearcell sweep writes the scenes it would run ...
    r = subprocess.run([sys.executable, "-m", "shearcell.cli", "sweep", str(tmp_path / "c.yaml"),
                        "--write", str(tmp_path / "cli")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, "-m", "shearcell.cli", "plan", str(tmp_path / "c.yaml")],
                       capture_output=True, text=True)
    assert r.returncode == 0 and "2 runs" in r.stdout, r.stderr
    # ... and the workflow writes the same scenes, number for number
    r = run_snakemake(tmp_path, "c.yaml", "out/runs/s-I0.1/scene.yaml", "out/runs/s-I0.2/scene.yaml")
    assert r.returncode == 0, r.stderr[-3000:]
    for name in runs:
        wf = (tmp_path / "out" / "runs" / name / "scene.yaml").read_text()
        assert wf == (tmp_path / "cli" / name / "scene.yaml").read_text() == runs[name].to_yaml()
        assert "kappa: 10000.0" in wf


def test_the_workflow_refuses_what_the_loader_refuses(tmp_path):
    (tmp_path / "c.yaml").write_text(CONFIG.replace("  N: 200\n", "  N: 200\n  N: 300\n"))
    with pytest.raises(SceneError, match="duplicate key 'N'"):
        load_config(tmp_path / "c.yaml")
    r = run_snakemake(tmp_path, "c.yaml", "-n")
    assert r.returncode != 0 and "duplicate key 'N'" in r.stderr + r.stdout, r.stderr[-2000:]


def test_later_files_and_overrides_update_the_earlier(tmp_path):
    (tmp_path / "a.yaml").write_text(CONFIG)
    (tmp_path / "b.yaml").write_text("defaults:\n  contact: {mu_p: 3e-1}\n")
    cfg = load_config([tmp_path / "a.yaml", tmp_path / "b.yaml"], {"results": "elsewhere"})
    assert cfg["defaults"]["contact"] == {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.3}
    assert cfg["results"] == "elsewhere"
