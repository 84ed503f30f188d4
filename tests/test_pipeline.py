"""The Snakemake pipeline runs end to end on a tiny sweep."""
import csv

import yaml

from conftest import TINY, run_snakemake


def snakemake(workdir, *extra):
    return run_snakemake(workdir, "tiny.yaml", *extra)


def test_pipeline_end_to_end(tmp_path):
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    r = snakemake(tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = list(csv.DictReader(open(tmp_path / "out" / "summary.csv")))
    import pyarrow.parquet as pq
    assert pq.read_table(tmp_path / "out" / "summary.parquet").column("run").to_pylist() == \
        ["tiny-I0.1", "tiny-I0.3"]
    assert [row["run"] for row in rows] == ["tiny-I0.1", "tiny-I0.3"]
    for row, I in zip(rows, (0.1, 0.3)):
        assert abs(float(row["gamma_dot"]) / I - 1) < 1e-3
        assert 0.3 < float(row["P_yy"]) < 2
        assert float(row["mu_se"]) > 0
    # a second invocation has nothing to do
    r = snakemake(tmp_path, "--dry-run")
    assert r.returncode == 0 and "Nothing to be done" in r.stdout + r.stderr


def test_pipeline_rejects_bad_config_before_running(tmp_path):
    bad = dict(TINY, sweeps=[{"name": "tiny", "product": {"contact.e": [1.5]}}])
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(bad))
    r = snakemake(tmp_path)
    assert r.returncode != 0
    assert "field 'contact.e': 1.5 is greater than the maximum of 1" in r.stdout + r.stderr
    assert not (tmp_path / "out").exists()
