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


def test_every_bench_script_imports_and_parses_its_arguments():
    """A benchmark whose import is broken (a renamed function) fails here, not on a user's
    cluster: each script's --help runs its imports and its argument parser."""
    import subprocess
    import sys
    scripts = sorted(p for p in (REPO / "bench").glob("bench_*.py"))
    assert len(scripts) >= 10
    code = ("import runpy, sys\n"
            "for path in sys.argv[1:]:\n"
            "    sys.argv = [path, '--help']\n"
            "    try:\n"
            "        runpy.run_path(path, run_name='__main__')\n"
            "    except SystemExit as exc:\n"
            "        assert exc.code in (0, None), (path, exc.code)\n")
    done = subprocess.run([sys.executable, "-c", code, *map(str, scripts)], cwd=REPO,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
