"""Grain trajectories read through MDAnalysis (H5MD, TRR) give the numbers of the LAMMPS-dump path
on the same frames; formats without what the analysis needs are refused by name.

This LAMMPS is built without the H5MD package (no ``dump h5md``), so the run's grain dump is
written in H5MD and TRR by MDAnalysis's writers (tests/trajwriter.py). Both store float32: the
observables agree with the float64 dump's to float32 round-off (tolerance 1e-6 of the larger of
|value| and se; a curve's column, 1e-6 of the largest value of it or of the quantity whose error
it is), and exactly (1e-12) with the dump path on a dump of the float32 values themselves.
"""
import json
import math
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from shearcell.analysis.readers import DumpReader
from shearcell.analysis.trajectory import TrajectoryReader, read_data_grains
from shearcell.analysis.errors import ShearcellError
from shearcell.run import run_scene
from shearcell.scene import Scene

from conftest import run_reanalyse, scene_dict
from dumpwriter import frame_text
from trajwriter import write_data, write_mdanalysis, write_trr

FLOAT32 = 1e-6     # relative, of max(|value|, se): float32 positions, velocities and box


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("trajectory") / "run"
    s = Scene.from_dict(scene_dict(
        name="traj", N=150, strain={"compression": 8, "preparation": 0.1, "transient": 0.1, "sampling": 0.3},
        output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02},
        observables=["rheology", "decomposition", "correlations", "force_distribution"]))
    run_scene(s, out)
    r = sh("shearcell", "analyse", out)
    assert r.returncode == 0, r.stderr
    frames = list(DumpReader(out / "grains.bin"))
    write_data(out.parent / "grains.data", frames[0])
    write_trr(out.parent / "grains.trr", frames)
    write_mdanalysis(out.parent / "grains.h5md", frames)
    return out


def sh(*args):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True)


def analyse(run, grains, out, *extra):
    """'shearcell analyse' of grains with the run's contact dump, window and shear rate."""
    s = json.loads((run / "summary.json").read_text())
    r = sh("shearcell", "analyse", "--grains", grains, "--contacts", run / "contacts.txt",
           "--shear-rate", repr(s["shear_rate"]), "--from-step", s["window"]["step_first"],
           "--to-step", s["window"]["step_last"], "--correlations", "--l-max", 5, "--force-distribution",
           "-o", out, *extra)
    assert r.returncode == 0, r.stderr
    return json.loads((out / "summary.json").read_text())


def close(a, b, se, rel):
    if a is None or b is None:
        return a is None and b is None
    scale = max(abs(a), abs(se or 0.0))
    return abs(a - b) <= rel * scale + 1e-300


def compare(a_dir, b_dir, rel):
    """Every observable (value and se) and every curve and frame column of two analyses."""
    a, b = (json.loads((d / "summary.json").read_text()) for d in (a_dir, b_dir))
    assert a["frames"]["read"] == b["frames"]["read"] > 0
    assert set(a["observables"]) == set(b["observables"]) and len(a["observables"]) > 30
    worst = 0.0
    for k, v in a["observables"].items():
        w = b["observables"][k]
        assert close(v["value"], w["value"], v.get("se"), rel), (k, v["value"], w["value"])
        # an error, like its value, to the stated tolerance of max(|value|, se): a float32 input moves
        # the per-frame values by ~1e-7 of themselves, and so their blocked spread by more of itself
        assert close(v.get("se"), w.get("se"), v["value"], rel), (k, v.get("se"), w.get("se"))
        if v["value"] is not None:
            worst = max(worst, abs(v["value"] - w["value"]) / max(abs(v["value"]), abs(v.get("se") or 0), 1e-300))
    assert set(a["not_computed"]) == set(b["not_computed"])
    import pyarrow.parquet as pq
    files = json.loads((a_dir / "manifest.json").read_text())["files"]
    assert files.keys() == json.loads((b_dir / "manifest.json").read_text())["files"].keys()
    for name in files:
        if not name.endswith(".parquet"):
            continue
        ta, tb = (pq.read_table(d / name).to_pydict() for d in (a_dir, b_dir))
        assert ta.keys() == tb.keys(), name
        for col in ta:
            x, y = np.asarray(ta[col]), np.asarray(tb[col])
            if x.dtype.kind in "fi":
                # an error column moves with the round-off of the values it is made of
                base = re.sub(r"_se(_predicted)?(_err)?$", "", col)
                ref = np.concatenate([x, np.asarray(ta.get(base, x), dtype=float)]).astype(float)
                scale = np.nanmax(np.abs(ref)) if np.isfinite(ref).any() else 1.0
                np.testing.assert_allclose(y, x, rtol=rel, atol=rel * scale, err_msg=f"{name}:{col}")
            else:
                assert (x == y).all(), f"{name}:{col}"
    return worst


@pytest.mark.parametrize("fmt", ["h5md", "trr"])
def test_trajectory_gives_the_dump_numbers(run, tmp_path, fmt):
    native = tmp_path / "native"
    analyse(run, run / "grains.bin", native)
    traj = tmp_path / fmt
    s = analyse(run, run.parent / f"grains.{fmt}", traj, "--topology", run.parent / "grains.data")
    worst = compare(native, traj, FLOAT32)
    assert 0 < worst < FLOAT32          # float32 storage is visible, and within its precision
    prov = s["provenance"]["inputs"]
    assert [os.path.basename(p["path"]) for p in prov] == [f"grains.{fmt}", "grains.data", "contacts.txt"]
    assert s["inputs"]["topology"] == [str(run.parent / "grains.data")]

    # exactly the dump path's numbers on a LAMMPS dump of the very values the trajectory holds
    reader = TrajectoryReader(run.parent / f"grains.{fmt}", run.parent / "grains.data")
    text = []
    for f in reader:
        b = f.box
        cols = {k: f[k] for k in ("id", "radius", "mass", "x", "y", "z", "vx", "vy", "vz")}
        text.append(frame_text(f.step, cols, (0.0, b.lx, 0.0, b.ly, 0.0, b.lz), b.xy))
    (tmp_path / "same.txt").write_text("".join(text))
    same = tmp_path / "same"
    analyse(run, tmp_path / "same.txt", same)
    compare(same, traj, 1e-12)


def test_grain_radii_and_masses_come_from_the_data_file(run):
    ids, r, m = read_data_grains(run.parent / "grains.data")
    f = next(iter(DumpReader(run / "grains.bin")))
    order = np.argsort(f["id"])
    assert np.array_equal(ids, f["id"][order])
    np.testing.assert_allclose(r, f["radius"][order], rtol=1e-15)
    np.testing.assert_allclose(m, f["mass"][order], rtol=1e-14)
    g = next(iter(TrajectoryReader(run.parent / "grains.h5md", run.parent / "grains.data")))
    assert g.step == f.step and g.box.dimension == 2 and g.coordinates == "wrapped"
    lo = np.array([f.box.xlo, f.box.ylo])
    np.testing.assert_allclose(np.column_stack([g["x"], g["y"]]),
                               np.column_stack([f["x"][order], f["y"][order]]) - lo, rtol=1e-6, atol=1e-5)


def refused(run, tmp_path, grains, *extra):
    r = sh("shearcell", "analyse", "--grains", grains, "--contacts", run / "contacts.txt", "--shear-rate", "0.1",
           "-o", tmp_path / "out", *extra)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "out" / "summary.json").exists()
    return r.stderr


def test_formats_without_what_the_analysis_needs_are_refused(run, tmp_path):
    frames = list(DumpReader(run / "grains.bin"))
    data = run.parent / "grains.data"
    # DCD and XTC store positions only
    for fmt in ("dcd", "xtc"):
        write_mdanalysis(tmp_path / f"g.{fmt}", frames, velocities=False, forces=False)
        err = refused(run, tmp_path, tmp_path / f"g.{fmt}", "--topology", data)
        assert f"g.{fmt}: frame 0" in err and f"no velocities ({fmt.upper()} stores none)" in err
    # an H5MD file written without velocities
    write_mdanalysis(tmp_path / "novel.h5md", frames, velocities=False, forces=False)
    err = refused(run, tmp_path, tmp_path / "novel.h5md", "--topology", data)
    assert "novel.h5md: frame 0" in err and "no velocities" in err
    # no topology: no radii, no masses
    err = refused(run, tmp_path, run.parent / "grains.h5md")
    assert "grains.h5md: a trajectory (H5MD) carries no grain radii or masses" in err and "--topology" in err
    # a data file without diameters (atom_style atomic), or with a massless grain
    text = data.read_text()
    (tmp_path / "atomic.data").write_text(text.replace("Atoms # sphere", "Atoms # atomic"))
    err = refused(run, tmp_path, run.parent / "grains.h5md", "--topology", tmp_path / "atomic.data")
    assert "atomic.data: line" in err and "atom_style atomic: no grain radii" in err
    lines = text.splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("Atoms")) + 2
    tok = lines[at].split()
    lines[at] = " ".join([*tok[:3], "0", *tok[4:]])
    (tmp_path / "massless.data").write_text("\n".join(lines) + "\n")
    err = refused(run, tmp_path, run.parent / "grains.h5md", "--topology", tmp_path / "massless.data")
    assert f"massless.data: line {at + 1}: density 0" in err and "mass" in err
    # a topology of another number of grains
    (tmp_path / "short.data").write_text("\n".join(lines[:at] + lines[at + 1:]) + "\n")
    err = refused(run, tmp_path, run.parent / "grains.h5md", "--topology", tmp_path / "short.data")
    assert "grains.h5md: 150 atoms, but the topology" in err and "has 149" in err
    # a topology with a LAMMPS dump: refused, the dump has its own radii
    err = refused(run, tmp_path, run / "grains.bin", "--topology", data)
    assert "a topology is for grain trajectories read through MDAnalysis" in err
    with pytest.raises(ShearcellError, match="no velocities"):
        list(TrajectoryReader(tmp_path / "g.dcd", data))


def test_reanalysis_workflow_reads_a_trajectory(run, tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    for name in ("grains.h5md", "grains.data"):
        shutil.copy(run.parent / name, work / name)
    shutil.copy(run / "contacts.txt", work / "contacts.txt")
    shutil.copy(run / "grains.bin", work / "grains.bin")
    s = json.loads((run / "summary.json").read_text())
    common = {"contacts": "contacts.txt", "shear_rate": s["shear_rate"], "from_step": s["window"]["step_first"]}
    cfg = {"results": "out", "dumpsets": {
        "dump": {"grains": "grains.bin", **common},
        "h5md": {"grains": "grains.h5md", "topology": "grains.data", **common}}}
    r = run_reanalyse(work, cfg)
    assert r.returncode == 0, r.stderr[-3000:]
    import shearcell
    res = shearcell.open_results(work / "out")
    t = res.table.set_index("run")
    for k in ("mu", "phi", "Z", "C", "beta", "f", "T", "P_yy"):
        a, b, se = t.loc["dump", k], t.loc["h5md", k], t.loc["dump", k + "_se"]
        assert math.isfinite(a) and abs(a - b) <= FLOAT32 * max(abs(a), se), k
    prov = res.run("h5md").summary["provenance"]["inputs"]
    assert [os.path.basename(p["path"]) for p in prov] == ["grains.h5md", "grains.data", "contacts.txt"]
