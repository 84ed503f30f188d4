"""The scene option output.insitu and the analysis that reads insitu.jsonl.

Real runs (N = 200, undamped e = 1 so that the in-situ and dumped pair forces are the same
numbers) made with the scene option and no flag. Their summary from insitu.jsonl must equal the
dump path's (the same folder without insitu.jsonl) on every observable, the correlation shells
and P(F) included; a damaged insitu.jsonl must be refused or replaced by the dump, saying so; a
folder completed the other way is rerun; several MPI ranks are refused naming the field.
"""
import json
import math
import shutil
import subprocess

import numpy as np
import pytest
import yaml

from shearcell.analysis.driver import InsituUnusable, analyse, analyse_rundir, contact_steps
from shearcell.analysis.errors import AnalysisError
from shearcell.analysis.readers import DumpReader
from shearcell.deck import render
from shearcell.analysis.integrity import file_record
from shearcell.run import RunRefused, run_scene
from shearcell.scene import Scene, SceneError, insitu_rank_refusal

from conftest import scene_dict


def data(insitu=True, **over):
    out = {"timeseries_every": 0.01, "grains_every": 0.01, "contacts_every": 0.01}
    if insitu is not None:
        out["insitu"] = insitu
    return scene_dict(contact={"e": 1.0, "mu_p": 0.5},
                      strain={"compression": 8, "preparation": 0.05, "transient": 0.0, "sampling": 0.1},
                      output=out, observables=["rheology", "structure", "decomposition", "accelerations"], **over)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A folder run by `shearcell run` on a scene with output.insitu: true (no --insitu)."""
    tmp = tmp_path_factory.mktemp("insitu_scene")
    path = tmp / "scene.yaml"
    path.write_text(yaml.safe_dump(data()))
    r = subprocess.run(["shearcell", "run", str(path), "-o", str(tmp / "r")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return tmp / "r"


def dump_copy(run, dest):
    """The same run folder without insitu.jsonl: the analysis must read contacts.txt."""
    shutil.copytree(run, dest)
    (dest / "insitu.jsonl").unlink()
    return dest


# --- the scene option -------------------------------------------------------------------------
def test_the_insitu_deck_differs_by_its_header_and_lists_the_records():
    on, off = Scene.from_dict(data(True)), Scene.from_dict(data(None))
    d_on, d_off = render(on), render(off)
    assert d_on.sha256 != d_off.sha256
    extra = [ln for ln in d_on.text.splitlines() if ln not in d_off.text.splitlines()]
    assert len(extra) == 1 and extra[0].startswith("#") and "in-situ" in extra[0]
    assert d_on.outputs == d_off.outputs + ["insitu.jsonl"]
    assert render(off, insitu=True).sha256 == d_on.sha256          # --insitu: the same deck
    assert "insitu" not in off.data["output"] and not off.insitu   # no default written into the record
    assert Scene.from_dict(data(False)).insitu is False and render(Scene.from_dict(data(False))).sha256 == d_off.sha256


@pytest.mark.parametrize("over, field", [
    ({"output": {"insitu": "yes"}}, "output.insitu"),
    ({"observables": ["accelerations"]}, "output.insitu"),
    ({"geometry": "walls"}, "output.insitu"),
])
def test_bad_insitu_scenes_are_refused_naming_the_field(over, field):
    d = data()
    for k, v in over.items():
        d[k] = {**d[k], **v} if isinstance(v, dict) else v
    with pytest.raises(SceneError, match=field.replace(".", r"\.")):
        Scene.from_dict(d)


def test_insitu_on_several_ranks_is_refused_naming_the_field(tmp_path):
    s = Scene.from_dict(data())
    assert insitu_rank_refusal(s, 1) is None and insitu_rank_refusal(Scene.from_dict(data(None)), 4) is None
    assert "output.insitu" in insitu_rank_refusal(s, 2)
    with pytest.raises(RunRefused, match=r"output\.insitu.*one MPI rank.*2 ranks"):
        run_scene(s, tmp_path / "r", np=2)
    assert not (tmp_path / "r" / "incomplete").exists()            # refused before anything ran


def test_the_scene_option_runs_the_insitu_engine(run):
    meta = json.loads((run / "meta.json").read_text())
    assert meta["insitu"] is True and meta["scene"]["output"]["insitu"] is True
    assert meta["command"][1:3] == ["-m", "shearcell.insitu"]
    assert meta["files"]["insitu.jsonl"] == file_record(run / "insitu.jsonl")
    assert meta["deck_sha256"] == render(Scene.from_dict(data())).sha256
    # the records are those of the contact dump's frames, which the analysis expects
    steps = [f.step for f in DumpReader(run / "contacts.txt", "entries", dimension=2)]
    assert steps == contact_steps(meta["derived"]) and len(steps) >= 8
    assert sorted(json.loads(ln)["step"] for ln in (run / "insitu.jsonl").read_text().splitlines()) == steps


def test_a_folder_completed_the_other_way_is_rerun(run, tmp_path):
    """A complete run without in-situ is not complete for an in-situ scene (and back): the deck's
    sha256 differs, so it is rerun (not refused as another scene's); then it is complete."""
    folder = tmp_path / "r"
    shutil.copytree(run, folder)
    plain = run_scene(Scene.from_dict(data(None)), folder)
    assert not plain.get("already_complete") and plain["insitu"] is False
    assert not (folder / "insitu.jsonl").exists() and "insitu.jsonl" not in plain["files"]
    # the in-situ engine does not change the run: the same trajectory, byte for byte
    for name in ("timeseries.txt", "grains.bin", "contacts.txt"):
        assert (folder / name).read_bytes() == (run / name).read_bytes(), name
    assert analyse_rundir(folder).summary["contact_source"] == "dump"
    again = run_scene(Scene.from_dict(data(True)), folder)
    assert not again.get("already_complete") and again["insitu"] is True
    assert (folder / "insitu.jsonl").exists()
    assert run_scene(Scene.from_dict(data(True)), folder).get("already_complete")


# --- the analysis reads it ----------------------------------------------------------------------
def close(a, b, rtol):
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return abs(a - b) <= rtol * max(abs(a), abs(b)) + 1e-300
    return a == b


@pytest.fixture(scope="module")
def run3d(tmp_path_factory):
    out = tmp_path_factory.mktemp("insitu_scene3d") / "r"
    assert run_scene(Scene.from_dict(data(dimension=3)), out)["insitu"] is True
    return out


@pytest.mark.parametrize("D", [2, 3])
def test_summary_from_insitu_equals_the_dump_paths(run, run3d, tmp_path, D):
    run = run if D == 2 else run3d
    ins = analyse_rundir(run)
    dump = analyse_rundir(dump_copy(run, tmp_path / "d"))
    assert ins.summary["dimension"] == D
    assert ins.summary["contact_source"] == "insitu" and dump.summary["contact_source"] == "dump"
    assert "contact_source_note" not in ins.summary
    a, b = ins.summary["observables"], dump.summary["observables"]
    assert set(a) == set(b) and {"C", "beta", "dF_y", "dl_x", "Z", "mu", "P", "T", "A", "f"} <= set(a)
    for k in b:            # every observable, its error and its block count
        for f in ("value", "se", "n_blocks"):
            assert close(a[k].get(f), b[k].get(f), 1e-9), (k, f, a[k].get(f), b[k].get(f))
    assert ins.summary["not_computed"] == dump.summary["not_computed"]
    assert ins.summary["frames"] == dump.summary["frames"] and ins.summary["frames"]["read"] >= 8
    assert ins.summary["window"] == dump.summary["window"]
    # the per-frame table: the same columns in the same order, the same numbers
    assert list(ins.table) == list(dump.table)
    for k, col in dump.table.items():
        x, y = np.asarray(ins.table[k], float), np.asarray(col, float)
        scale = np.abs(y).max() if k.startswith(("s_Fyla", "s_Fxla")) else np.abs(y)   # sums that cancel
        assert np.all(np.abs(x - y) <= 1e-9 * scale + 1e-300), k
    # the stress carries the grain dump's kinetic part in both
    assert np.all(ins.table["stress_has_kinetic"]) and "sigk_xy" in ins.table
    for k, col in dump.curves["error_vs_strain"].items():
        np.testing.assert_allclose(ins.curves["error_vs_strain"][k], col, rtol=1e-9, err_msg=k)
    # provenance: the files each was computed from, with their hashes
    names = {r["path"]: r["sha256"] for r in ins.summary["provenance"]["inputs"]}
    assert set(names) == {"timeseries.txt", "grains.bin", "insitu.jsonl"}
    assert names["insitu.jsonl"] == file_record(run / "insitu.jsonl")["sha256"]
    assert {r["path"] for r in dump.summary["provenance"]["inputs"]} == {"timeseries.txt", "grains.bin", "contacts.txt"}
    assert ins.summary["provenance"]["contact_source"] == "insitu"
    assert ins.summary["cost"]["bytes_read"] < dump.summary["cost"]["bytes_read"]


def damaged(run, dest, edit):
    """A copy of the run whose insitu.jsonl went through ``edit`` (text -> text) and whose meta.json
    records the damaged file, as if the run had written it so (the hash check passes)."""
    shutil.copytree(run, dest)
    p = dest / "insitu.jsonl"
    p.write_text(edit(p.read_text()))
    meta = json.loads((dest / "meta.json").read_text())
    meta["files"]["insitu.jsonl"] = file_record(p)
    (dest / "meta.json").write_text(json.dumps(meta))
    return dest


def drop_middle(text):
    lines = text.splitlines(keepends=True)
    return "".join(lines[:3] + lines[4:])


def half_last(text):
    lines = text.splitlines(keepends=True)
    return "".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2]


@pytest.mark.parametrize("edit, why", [(drop_middle, "no record of 1 of the"), (half_last, "cut short")],
                         ids=["a-frame-missing", "half-a-line"])
def test_damaged_records_fall_back_to_the_dump_saying_so(run, tmp_path, edit, why, capsys):
    full = analyse_rundir(dump_copy(run, tmp_path / "d"))
    folder = damaged(run, tmp_path / "bad", edit)
    res = analyse_rundir(folder)
    assert res.summary["contact_source"] == "dump" and why in res.summary["contact_source_note"]
    assert why in capsys.readouterr().err
    assert res.summary["frames"]["read"] == full.summary["frames"]["read"]          # never fewer frames
    assert res.summary["observables"]["C"]["value"] == full.summary["observables"]["C"]["value"]
    # without contacts.txt there is nothing to fall back on: a clear error
    (folder / "contacts.txt").unlink()
    with pytest.raises(AnalysisError, match=why + ".*no contacts.txt"):
        analyse_rundir(folder)


def test_a_changed_insitu_file_is_not_read(run, tmp_path):
    folder = tmp_path / "c"
    shutil.copytree(run, folder)
    p = folder / "insitu.jsonl"
    p.write_text(p.read_text().replace('"step": ', '"step":  ', 1))    # same records, other bytes
    res = analyse_rundir(folder)
    assert res.summary["contact_source"] == "dump" and "changed after the run" in res.summary["contact_source_note"]


def test_analyse_with_records_refuses_what_they_cannot_give(run, tmp_path):
    steps = contact_steps(json.loads((run / "meta.json").read_text())["derived"])
    with pytest.raises(InsituUnusable, match=r"no record of 1 of the"):
        analyse(run / "grains.bin", insitu=run / "insitu.jsonl", insitu_steps=steps + [steps[-1] + 1])
    with pytest.raises(InsituUnusable, match="no P\\(F\\) counts in the record"):    # the scene did not ask
        analyse(run / "grains.bin", insitu=run / "insitu.jsonl", force_distribution=True)
    # another run's records: the volumes are not the grain frames'
    other = tmp_path / "other.jsonl"
    other.write_text("".join(json.dumps({**json.loads(ln), "V": json.loads(ln)["V"] * 1.01}) + "\n"
                             for ln in (run / "insitu.jsonl").read_text().splitlines()))
    with pytest.raises(InsituUnusable, match="is not of the grain frame"):
        analyse(run / "grains.bin", insitu=other)
    # a grain frame without its record is a frame without a partner, as in the dump path
    with pytest.raises(AnalysisError, match="1 grain frame\\(s\\) without a record"):
        analyse(run / "grains.bin", insitu=damaged(run, tmp_path / "m", drop_middle) / "insitu.jsonl",
                keep_step=lambda s: s in set(steps))


# --- the correlation shells in-situ ---------------------------------------------------------------
@pytest.fixture(scope="module")
def corr_run(tmp_path_factory):
    """Dense (fixed packing, many contacts), undamped, with 'correlations' and 'force_distribution'."""
    d = data(loading={"protocol": "volume", "nu": 0.82, "gamma_dot": 0.05},
             correlation={"l_max": 3, "dl": 0.25, "sectors": 4})
    d["observables"] = ["rheology", "correlations", "force_distribution"]
    out = tmp_path_factory.mktemp("insitu_corr") / "r"
    assert run_scene(Scene.from_dict(d), out)["insitu"] is True
    return out


def test_correlation_shells_and_force_distribution_from_insitu_equal_the_dump_paths(corr_run, tmp_path):
    recs = [json.loads(ln) for ln in (corr_run / "insitu.jsonl").read_text().splitlines()]
    assert all(r["corr"]["l_max"] == 3 and len(r["corr"]["s"]) == 12 and len(r["corr"]["ss"]) == 4 for r in recs)
    ins = analyse_rundir(corr_run)
    dump = analyse_rundir(dump_copy(corr_run, tmp_path / "d"))
    assert ins.summary["contact_source"] == "insitu" and dump.summary["contact_source"] == "dump"
    ci, cd = dict(ins.summary["correlation"]), dict(dump.summary["correlation"])
    gi, gd = ci.pop("grain_centred"), cd.pop("grain_centred")
    # pair counts and products are the same; the pair distances (and so each merged shell's l)
    # come from periodic images of boxes equal to round-off, and grain loads are summed in each
    # path's order: equal to round-off
    for a, b in ((ci, cd), (gi, gd)):
        assert a.keys() == b.keys()
        for k in a:
            same = b[k] if isinstance(b[k], (str, type(None))) else pytest.approx(b[k], rel=1e-12)
            assert a[k] == same, k
    assert dump.curves["correlation"]["pairs"].sum() > 10_000       # the shells are not empty
    assert ins.summary["force_distribution"] == dump.summary["force_distribution"]
    assert dump.summary["force_distribution"]["contacts"] > 1000
    assert close(ins.summary["observables"]["PF_tail_decay"]["value"], dump.summary["observables"]["PF_tail_decay"]["value"], 0)
    for name in ("correlation", "grain_correlation", "xi_theta", "force_distribution"):
        for k, col in dump.curves[name].items():
            if np.asarray(col).dtype.kind in "US":         # the P(F) table's 'scale' column
                assert list(ins.curves[name][k]) == list(col)
            else:
                np.testing.assert_allclose(ins.curves[name][k], col, rtol=1e-12, atol=0, err_msg=f"{name}.{k}")
    for k in ("xi", "xi_fit", "a0", "theta0", "xi_g"):
        a, b = ins.summary["observables"][k], dump.summary["observables"][k]
        assert close(a["value"], b["value"], 1e-12) and a.get("status") == b.get("status"), k


def test_records_without_the_shell_sums_fall_back_to_the_dump(corr_run, tmp_path):
    def strip(text):
        lines = text.splitlines()
        r = json.loads(lines[2])
        r.pop("corr")
        return "\n".join(lines[:2] + [json.dumps(r)] + lines[3:]) + "\n"
    res = analyse_rundir(damaged(corr_run, tmp_path / "bad", strip))
    assert res.summary["contact_source"] == "dump"
    assert "no correlation shell sums" in res.summary["contact_source_note"]


@pytest.mark.parametrize("ranks", [1, 2])
def test_the_workflow_declares_the_records_and_refuses_several_ranks(tmp_path, ranks):
    """Snakemake (dry run): an in-situ scene's run declares insitu.jsonl; on 2 ranks the workflow
    stops before any job, naming output.insitu."""
    from conftest import run_snakemake
    cfg = {"results": "results", "mpi_ranks": ranks, "timeout": 600,
           "defaults": {**data(), "loading": {"protocol": "pressure", "P": 1.0}},
           "sweeps": [{"name": "ins", "product": {"loading.I": [0.1]}}]}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    r = run_snakemake(tmp_path, "c.yaml", "-n")
    if ranks == 1:
        assert r.returncode == 0, r.stderr
        assert "results/runs/ins-I0.1/insitu.jsonl" in r.stdout + r.stderr
    else:
        assert r.returncode != 0
        assert "output.insitu" in r.stdout + r.stderr and "one MPI rank" in r.stdout + r.stderr


def test_control_rate_box_change_after_the_force_computation(tmp_path):
    """Control 'rate' (fix deform/pressure) changes L_y at the end of the step, after the in-situ
    reduction: the records' volume is one step behind the dump's. The contact stress and n_c are
    rescaled to the grain frame's volume (then equal to the dump path's to round-off); the shell
    sums, whose box cannot be rescaled, are not used: the dump is read, saying why."""
    d = data(loading={"protocol": "pressure", "I": 0.1, "control": "rate"})
    d["observables"] = ["rheology", "correlations"]
    d["correlation"] = {"l_max": 3, "dl": 0.25, "sectors": 0}
    out = tmp_path / "r"
    run_scene(Scene.from_dict(d), out)
    recs = {json.loads(ln)["step"]: json.loads(ln) for ln in (out / "insitu.jsonl").read_text().splitlines()}
    dump = analyse(out / "grains.bin", out / "contacts.txt")
    V = dict(zip(dump.table["step"].tolist(), dump.table["V"]))
    assert max(abs(r["V"] / V[s] - 1) for s, r in recs.items()) > 1e-9        # the box did lag
    ins = analyse(out / "grains.bin", insitu=out / "insitu.jsonl")
    for k in ("n_c", "sigc_xy", "sigc_yx", "sigc_yy", "P", "P_yy", "tau", "mu", "Z", "s_Fylab"):
        np.testing.assert_allclose(ins.table[k], dump.table[k], rtol=1e-12, atol=0, err_msg=k)
    res = analyse_rundir(out)
    assert res.summary["contact_source"] == "dump"
    assert "not the frame's" in res.summary["contact_source_note"]
