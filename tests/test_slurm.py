"""Runs on a real SLURM cluster through the project's profile (profiles/slurm).

The cluster (munge, slurmctld, slurmd) is started by the fixture from Debian's packages, which
``make test`` installs (scripts/install-slurm.sh). These tests fail, never skip, without them.
"""
import json
import math
import os
import subprocess
import time

import numpy as np
import pytest
import yaml

from shearcell.analysis.readers import DumpReader
from shearcell.outputs import binary_frame_spans

from conftest import REPO
from slurm_cluster import SlurmCluster


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    missing = SlurmCluster.available()
    assert missing is None, f"SLURM is not installed ({missing}): run scripts/install-slurm.sh"
    c = SlurmCluster(tmp_path_factory.mktemp("slurm")).start()
    yield c
    c.stop()


def snakemake(workdir, config: dict, env: dict, *extra, timeout=900):
    (workdir / "sweep.yaml").write_text(yaml.safe_dump(config))
    env = dict(env, XDG_CACHE_HOME=str(workdir / "cache"))
    return subprocess.run(
        ["timeout", "-s", "INT", str(timeout), "snakemake", "--snakefile", str(REPO / "Snakefile"),
         "--directory", str(workdir), "--configfile", str(workdir / "sweep.yaml"), *extra],
        capture_output=True, text=True, env=env)


def on_cluster(c: SlurmCluster):
    return ["--workflow-profile", str(REPO / "profiles" / "slurm"),
            "--slurm-init-seconds-before-status-checks", "2",
            "--default-resources", f"slurm_partition={c.partition}", "runtime=30", "mem_mb=1000"]


SWEEP = {
    "results": "out",
    "mpi_ranks": 2,
    "defaults": {
        "dimension": 2, "N": 300, "seed": 11,
        "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
        "loading": {"protocol": "pressure"},
        "strain": {"compression": 5, "preparation": 0.3, "transient": 0.1, "sampling": 0.6},
        "output": {"timeseries_every": 0.01, "grains_every": 0.05, "contacts_every": 0.05,
                   "checkpoint_every": 0.25},
        "observables": ["rheology", "structure", "decomposition"],
    },
    "sweeps": [{"name": "demo", "product": {"loading.I": [0.05, 0.2]}}],
}


def test_sweep_on_the_cluster_equals_the_local_sweep(cluster, tmp_path):
    local, remote = tmp_path / "local", tmp_path / "cluster"
    local.mkdir()
    remote.mkdir()
    r = snakemake(local, SWEEP, os.environ, "--cores", "2")
    assert r.returncode == 0, r.stderr[-3000:]
    r = snakemake(remote, SWEEP, cluster.env, *on_cluster(cluster))
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stderr.count("has been submitted with SLURM jobid") >= 4      # simulate and analyse
    for run in ("demo-I0.05", "demo-I0.2"):
        a = json.loads((local / "out" / "runs" / run / "summary.json").read_text())
        b = json.loads((remote / "out" / "runs" / run / "summary.json").read_text())
        assert a["observables"] == b["observables"], run      # the same numbers, to the last digit
        ma = json.loads((local / "out" / "runs" / run / "meta.json").read_text())
        mb = json.loads((remote / "out" / "runs" / run / "meta.json").read_text())
        assert ma["files"]["grains.bin"] == mb["files"]["grains.bin"]
        # two ranks in both places: mpirun here; inside the one-node batch job mpirun with its fork
        # launcher (srun would turn SLURM's SIGTERM into SIGKILL: no checkpoint at the step reached)
        assert ma["launcher"] == mb["launcher"] == "mpirun"
        assert ma["mpi_ranks_in_log"] == mb["mpi_ranks_in_log"] == 2
        assert mb["command"][1:5] == ["-launcher", "fork", "-np", "2"] and "-launcher" not in ma["command"]
        log = (remote / "out" / "runs" / run / "log.lammps").read_text()
        assert "on 2 procs" in log and "MPI processor grid" in log
    # the jobs asked SLURM for the rules' resources: tasks=2 with one CPU each, mpi=srun
    assert "tasks=2, mpi=srun, cpus_per_task=1" in r.stderr


def strain_block_mean(path, key: str, strain_lo: float, block: float = 2.0):
    """Mean of a column over strain >= strain_lo and its error from means of ``block`` strain."""
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq
        t = pq.read_table(path).to_pydict()
        s, x = np.array(t["strain"]), np.array(t[key], dtype=float)
    else:
        cols = open(path).readline().split()[1:]
        data = np.loadtxt(path)
        s, x = data[:, cols.index("strain")], data[:, cols.index(key)]
    keep = s >= strain_lo
    s, x = s[keep], x[keep]
    edges = np.arange(strain_lo, s.max() + 1e-9, block)
    means = [x[(s >= e) & (s < e + block)].mean() for e in edges if ((s >= e) & (s < e + block)).sum() > 1]
    assert len(means) >= 4
    return float(np.mean(x)), float(np.std(means, ddof=1) / math.sqrt(len(means)))


def expected_steps(meta: dict) -> dict:
    d = meta["derived"]
    first = d["step_sample0"]
    grains = list(range(-(-first // d["every_grains"]) * d["every_grains"], d["step_end"] + 1, d["every_grains"]))
    ts0 = d["steps_compress"]
    ts = list(range(-(-ts0 // d["every_ts"]) * d["every_ts"], d["step_end"] + 1, d["every_ts"]))
    return {"grains": grains, "timeseries": ts}


LONG = {
    "results": "out",
    "max_runtime": 1,                 # one-minute jobs: the run needs several
    "defaults": {
        "dimension": 2, "N": 1500, "seed": 5,
        "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
        "loading": {"protocol": "pressure", "I": 0.1},
        # long enough to outlast a one-minute job with the every-N barostat (16 strain fitted in
        # one job once the barostat stopped acting every step)
        "strain": {"compression": 5, "preparation": 1.0, "transient": 1.0, "sampling": 24},
        "output": {"timeseries_every": 0.02, "grains_every": 0.2, "contacts_every": 0.2,
                   "checkpoint_every": 2.0},
        "observables": ["rheology"],
    },
    "scenes": [{"name": "long"}],
}


def test_a_job_stopped_by_its_time_limit_is_resumed_by_the_next(cluster, tmp_path):
    remote, local = tmp_path / "cluster", tmp_path / "local"
    remote.mkdir()
    local.mkdir()
    # the uninterrupted reference runs here at the same time
    (local / "scene.yaml").write_text(yaml.safe_dump(dict(LONG["defaults"], name="long")))
    ref = subprocess.Popen(["shearcell", "run", str(local / "scene.yaml"), "-o", str(local / "run")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    r = snakemake(remote, LONG, cluster.env, *on_cluster(cluster), timeout=1200)
    _, err = ref.communicate()
    assert ref.returncode == 0, err
    assert r.returncode == 0, r.stderr[-3000:]
    run = remote / "out" / "runs" / "long"
    meta = json.loads((run / "meta.json").read_text())
    assert len(meta["sessions"]) >= 2, "the first job was expected to reach its limit"
    assert all(s["outcome"] == "interrupted" for s in meta["sessions"][:-1])
    # each job read its time left from SLURM (one minute, less what Snakemake took to start)
    assert all(0 < s["walltime_seconds"] <= 60 for s in meta["sessions"]), meta["sessions"]
    assert meta["restarts"] == [s["resumed_from_step"] for s in meta["sessions"][1:]]
    # exactly the frames of an uninterrupted run, no frame lost or doubled
    want = expected_steps(meta)
    assert [s for s, _, _ in binary_frame_spans(run / "grains.bin")] == want["grains"]
    assert [f.step for f in DumpReader(run / "contacts.txt", kind="entries")] == want["grains"]
    assert np.loadtxt(run / "timeseries.txt")[:, 0].astype(int).tolist() == want["timeseries"]
    ref_meta = json.loads((local / "run" / "meta.json").read_text())
    assert expected_steps(ref_meta) == want
    # statistics within their errors of the uninterrupted run, over the same strain window, with
    # errors from means of 2-strain blocks (Z stays correlated over a strain; the trajectories
    # differ after a restart, only
    # their statistics can agree)
    a = json.loads((run / "summary.json").read_text())
    subprocess.run(["shearcell", "analyse", str(local / "run")], check=True, capture_output=True)
    b = json.loads((local / "run" / "summary.json").read_text())
    lo = max(a["steady_state"]["window_start_strain"], b["steady_state"]["window_start_strain"])
    for name, key in (("timeseries.txt", "Pyy"), ("timeseries.txt", "mu"), ("timeseries.txt", "phi"),
                      ("frames.parquet", "Z")):
        (ma, sa), (mb, sb) = (strain_block_mean(d / name, key, lo) for d in (run, local / "run"))
        assert abs(ma - mb) < 4 * math.hypot(sa, sb), (key, ma, sa, mb, sb)
    d = meta["derived"]
    lo = d["steps_compress"] + a["timeseries"]["strain_lo"] / (d["gamma_dot"] * d["dt"])
    inside = {s for s in meta["restarts"] if lo <= s < d["step_end"]}
    assert inside and inside <= set(a["run_setups"]["setup_steps"])
    assert a["run_setups"]["matters"] is False, a["run_setups"]
