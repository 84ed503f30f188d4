"""Re-analysis as a workflow: a run analysed from its dumps alone equals 'shearcell analyse RUNDIR'
and gathers into the same table; outputs appear all or none; the Snakemake entry point."""
import csv
import json
import os
import shutil
import subprocess

import pytest
import yaml

from shearcell.analysis.errors import AnalysisError
from shearcell.analysis.gather import gather, run_row
from shearcell.analysis.integrity import write_outputs
from shearcell.analysis.readers import DumpReader
from shearcell.run import run_scene
from shearcell.scene import Scene

from conftest import REPO, run_reanalyse, scene_dict
from dumpwriter import frame_text


@pytest.fixture(scope="module")
def rundir(tmp_path_factory):
    out = tmp_path_factory.mktemp("reanalysis") / "run"
    s = Scene.from_dict(scene_dict(
        name="re", N=150, strain={"compression": 8, "preparation": 0.1, "transient": 0.1, "sampling": 0.3},
        output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02},
        observables=["rheology", "decomposition", "accelerations"]))
    run_scene(s, out)
    r = subprocess.run(["shearcell", "analyse", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return out


def sh(*args):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True)


def external(rundir, dest, *extra):
    """The run's dumps alone (no meta.json, no log), analysed on the run's window and shear rate."""
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("grains.bin", "contacts.txt"):
        shutil.copy(rundir / name, dest / name)
    s = json.loads((rundir / "summary.json").read_text())
    r = sh("shearcell", "analyse", "--grains", dest / "grains.bin", "--contacts", dest / "contacts.txt",
           "--shear-rate", repr(s["shear_rate"]), "--from-step", s["window"]["step_first"],
           "--to-step", s["window"]["step_last"], "-o", dest / "out", *extra)
    assert r.returncode == 0, r.stderr
    return dest / "out"


def test_dumps_alone_give_the_run_numbers_and_the_same_table(rundir, tmp_path):
    out = external(rundir, tmp_path / "ext")
    run_s = json.loads((rundir / "summary.json").read_text())
    ext_s = json.loads((out / "summary.json").read_text())
    assert ext_s["frames"]["read"] == run_s["frames"]["read"]
    assert set(ext_s["observables"]) == set(run_s["observables"])
    for k, v in run_s["observables"].items():
        assert ext_s["observables"][k]["value"] == pytest.approx(v["value"], rel=1e-12, abs=1e-15), k
        if v["se"] is None:      # no error bar (e.g. too few blocks): none for the dumps alone either
            assert ext_s["observables"][k]["se"] is None, k
        else:
            assert ext_s["observables"][k]["se"] == pytest.approx(v["se"], rel=1e-12, abs=1e-15), k
    prov = ext_s["provenance"]
    assert [(i["path"], i["bytes"]) for i in prov["inputs"]] == [
        (str((tmp_path / "ext" / n).resolve()), (rundir / n).stat().st_size) for n in ("grains.bin", "contacts.txt")]
    import hashlib
    assert prov["inputs"][0]["sha256"] == hashlib.sha256((rundir / "grains.bin").read_bytes()).hexdigest()
    assert prov["assumed"]["shear_rate"] == {"value": run_s["shear_rate"], "source": "given"}
    assert prov["assumed"]["window"]["selection"] == {"from_step": run_s["window"]["step_first"],
                                                      "to_step": run_s["window"]["step_last"]}
    # gather: one table with both, the same numbers in every observable column
    csv_path, _ = gather([rundir, out], tmp_path / "t" / "summary.csv")
    a, b = list(csv.DictReader(open(csv_path)))
    assert a["source"] == "run" and b["source"] == "dumps" and b["run"] == "out"
    for k in run_s["observables"]:
        for col in (k, k + "_se"):
            if a[col] == "":        # blank in both: no value (e.g. an error bar with too few blocks)
                assert b[col] == "", col
            else:
                assert float(b[col]) == pytest.approx(float(a[col]), rel=1e-12, abs=1e-15), col
    # and the report takes it
    r = sh("shearcell", "report", rundir, out, "-o", tmp_path / "report")
    assert r.returncode == 0, r.stderr
    prov_rows = list(csv.DictReader(open(tmp_path / "report" / "provenance.csv")))
    assert prov_rows[1]["source"] == "dumps" and prov["inputs"][0]["sha256"] in prov_rows[1]["inputs"]


def test_shear_rate_from_the_tilt_with_the_log_beside_the_dumps(rundir, tmp_path):
    s = json.loads((rundir / "summary.json").read_text())
    dest = tmp_path / "withlog"
    dest.mkdir()
    for name in ("grains.bin", "contacts.txt", "log.lammps"):
        shutil.copy(rundir / name, dest / name)
    r = sh("shearcell", "analyse", "--grains", dest / "grains.bin", "--contacts", dest / "contacts.txt",
           "--from-step", s["window"]["step_first"], "-o", dest / "out")
    assert r.returncode == 0, r.stderr
    e = json.loads((dest / "out" / "summary.json").read_text())
    # the time series' true rate over the same window, from the dumps' own tilt and the log's dt
    assert e["shear_rate"] == pytest.approx(s["shear_rate"], rel=2e-4)
    assert e["provenance"]["assumed"]["shear_rate"]["source"].startswith("from the box tilt of the frames and dt = ")
    assert str(dest / "log.lammps") in e["assumed"]["gamma_dot"]
    # the same with --dt and no log; and a strain window picks the frames by tilt strain
    (dest / "log.lammps").unlink()
    dt = json.loads((rundir / "meta.json").read_text())["derived"]["dt"]
    r = sh("shearcell", "analyse", "--grains", dest / "grains.bin", "--contacts", dest / "contacts.txt",
           "--dt", repr(dt), "--from-strain", "0.1", "-o", dest / "out2")
    assert r.returncode == 0, r.stderr
    e2 = json.loads((dest / "out2" / "summary.json").read_text())
    assert e2["window"]["strain_first"] >= 0.1 - 1e-9 and e2["window"]["strain_first"] < 0.1 + 0.021
    all_frames = len(list(DumpReader(dest / "grains.bin")))
    assert e2["frames"]["read"] == all_frames - round(e2["window"]["strain_first"] / 0.02)


def test_outputs_appear_all_or_none(rundir, tmp_path):
    out = external(rundir, tmp_path / "ext")
    before = run_row(out)

    def killed(path):
        raise KeyboardInterrupt   # a kill after the first file was renamed into place

    with pytest.raises(KeyboardInterrupt):
        write_outputs(out, {"frames.parquet": lambda p: p.write_bytes(b"new"), "summary.json": killed})
    assert (out / "frames.parquet").read_bytes() == b"new" and not (out / "manifest.json").exists()
    with pytest.raises(AnalysisError, match=r"no manifest.json \(an unfinished analysis; run 'shearcell analyse' "):
        run_row(out)
    r = sh("shearcell", "gather", out, "-o", tmp_path / "t.csv")
    assert r.returncode == 1 and "Traceback" not in r.stderr and "unfinished analysis" in r.stderr
    # analysed again: complete; a file changed afterwards is refused
    out = external(rundir, tmp_path / "ext")
    assert run_row(out)["mu"] == before["mu"]
    (out / "frames.parquet").write_bytes(b"other")
    with pytest.raises(AnalysisError, match=r"frames.parquet differs from the analysis recorded in manifest.json"):
        run_row(out)
    # outputs of a previous analysis that the new one does not write are removed
    out = external(rundir, tmp_path / "ext", "--force-distribution")
    assert (out / "force_distribution.parquet").exists()
    out = external(rundir, tmp_path / "ext")
    assert not (out / "force_distribution.parquet").exists()
    assert json.loads((out / "manifest.json").read_text())["files"].keys() == {
        "frames.parquet", "error_vs_strain.parquet", "summary.json"}


def test_snakemake_reanalyses_dump_sets_into_one_table_and_report(rundir, tmp_path):
    work = tmp_path / "work"
    (work / "a").mkdir(parents=True)
    (work / "b").mkdir()
    shutil.copy(rundir / "grains.bin", work / "a" / "grains.bin")
    shutil.copy(rundir / "contacts.txt", work / "a" / "contacts.txt")
    for f in DumpReader(rundir / "grains.bin"):   # set b: per-step text files, a glob
        b = f.box
        (work / "b" / f"dump.{f.step}.txt").write_text(frame_text(
            f.step, f.columns, (b.xlo, b.xlo + b.lx, b.ylo, b.ylo + b.ly, b.zlo, b.zlo + b.lz), b.xy))
    shutil.copy(rundir / "contacts.txt", work / "b" / "pairs.txt")
    s = json.loads((rundir / "summary.json").read_text())
    common = {"shear_rate": s["shear_rate"], "from_step": s["window"]["step_first"]}
    cfg = {"results": "out", "dumpsets": {
        "set-a": {"grains": "a/grains.bin", "contacts": "a/contacts.txt", **common},
        "set-b": {"grains": "b/dump.*.txt", "contacts": "b/pairs.txt", **common}}}
    r = run_reanalyse(work, cfg)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = list(csv.DictReader(open(work / "out" / "summary.csv")))
    assert [row["run"] for row in rows] == ["set-a", "set-b"]
    for k in s["observables"]:
        assert float(rows[0][k]) == pytest.approx(s["observables"][k]["value"], rel=1e-12, abs=1e-15), k
        assert float(rows[1][k]) == pytest.approx(s["observables"][k]["value"], rel=1e-12, abs=1e-15), k
    assert (work / "out" / "report" / "index.html").exists()
    # a bad config is refused before anything runs
    cfg["dumpsets"]["set-a"]["colour"] = "red"
    (work / "cfg.yaml").write_text(yaml.safe_dump(cfg))
    r = subprocess.run(["snakemake", "--snakefile", str(REPO / "workflow" / "reanalyse.smk"), "--directory", str(work),
                        "--configfile", str(work / "cfg.yaml"), "--cores", "1", "--dry-run"],
                       capture_output=True, text=True, env=dict(os.environ, XDG_CACHE_HOME=str(work / "cache")))
    assert r.returncode != 0 and "colour" in r.stdout + r.stderr
