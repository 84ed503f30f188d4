"""The workflows read their config files as ``shearcell`` does: a repeated key or an alias bomb in a
file given to Snakemake (--configfile) is refused, naming the file and line, in bounded time, before
anything runs. Real Snakemake dry-runs."""
import os
import subprocess

import pytest
import yaml

from conftest import REPO, TINY

#: a hang is a failure: no dry-run here needs more than a fraction of this on a loaded machine
BOUND_SECONDS = 300


def bomb(levels: int = 9) -> str:
    """An alias bomb: 10^levels leaves from a few hundred bytes (YAML 'billion laughs')."""
    out = ["lol0: &l0 [x, x, x, x, x, x, x, x, x, x]"]
    out += [f"lol{k}: &l{k} [{', '.join([f'*l{k - 1}'] * 10)}]" for k in range(1, levels)]
    return "\n".join(out) + "\n"


def dry_run(work, snakefile, configfile):
    env = dict(os.environ, XDG_CACHE_HOME=str(work / "cache"))
    return subprocess.run(["timeout", "-s", "KILL", str(BOUND_SECONDS), "snakemake", "--snakefile", str(snakefile),
                           "--directory", str(work), "--configfile", str(work / configfile), "--cores", "1",
                           "--dry-run"], capture_output=True, text=True, env=env)


def reanalyse_config(work):
    (work / "g.txt").write_text("")
    return {"results": "out", "dumpsets": {"a": {"grains": "g.txt"}}, "target_error": {"mu": 0.02}}


@pytest.mark.parametrize("snakefile", ["Snakefile", "workflow/reanalyse.smk"])
def test_repeated_key_and_alias_bomb_are_refused(tmp_path, snakefile):
    cfg = TINY if snakefile == "Snakefile" else reanalyse_config(tmp_path)
    text = yaml.safe_dump(cfg, sort_keys=False)
    # the key repeated at the end: Snakemake's loader would take the last value silently
    (tmp_path / "dup.yaml").write_text(text + "results: elsewhere\n")
    r = dry_run(tmp_path, REPO / snakefile, "dup.yaml")
    out = r.stdout + r.stderr
    assert r.returncode not in (0, -9, 137), out[-2000:]
    line = text.count("\n") + 1
    assert f"dup.yaml: line {line}: not valid YAML (duplicate key 'results' (first at line 1)" in out, out[-2000:]
    (tmp_path / "bomb.yaml").write_text(text + bomb())
    r = dry_run(tmp_path, REPO / snakefile, "bomb.yaml")
    out = r.stdout + r.stderr
    assert r.returncode not in (0, -9, 137), "not refused within the bound: " + out[-2000:]
    assert "bomb.yaml: line" in out and "aliases" in out, out[-2000:]
    assert not (tmp_path / "out").exists()
    # the same config without them still plans
    (tmp_path / "ok.yaml").write_text(text)
    r = dry_run(tmp_path, REPO / snakefile, "ok.yaml")
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
