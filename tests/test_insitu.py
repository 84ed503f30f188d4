"""In-situ contact reductions (shearcell.insitu) against the dump path and LAMMPS's virial.

The same real run writes both: the in-situ records (computed in memory at each dump step) and
grains.bin + contacts.txt (%.17g), which the dump path reads back. Both feed
observables.frame_record, so their contact sums must agree to round-off; the contact stress must
equal the engine's virial (virial.txt, 'compute pressure NULL virial': pair forces only).
"""
import numpy as np
import pytest

from shearcell.analysis.driver import analyse
from shearcell.analysis.summary import Context, summarise
from shearcell.deck import render
from shearcell.analysis.insitu_records import read_records, summarise_records
from shearcell.run import RunRefused, run_deck
from shearcell.scene import Scene

from conftest import scene_dict

AXES = "xyz"
# the contact quantities of the per-frame record (no velocities in the in-situ one): geometry and
# counts, exact whatever the damping; forces, exact only without damping (with damping the dump's
# pair/local re-evaluates it with end-of-step velocities, docs/engine-facts.md; the in-situ one is the
# force computation's, as the virial test shows)
GEOMETRY_KEYS = ["V", "n_pairs", "N_c", "n_c", "N", "d_mean", "phi", "n_m", "Z", "Z_nr", "rattler_fraction"] \
    + [f"s_{p}{m}" for p in ("Fyl", "Fxl") for m in ("b", "b2")]
FORCE_KEYS = ["F_mean"] + [f"s_{p}{m}" for p in ("Fyl", "Fxl") for m in ("a2", "ab")] \
    + [f"sigc_{a}{b}" for a in "xy" for b in "xy"]
POOLED_GEOMETRY = ["Z", "Z_nr", "rattler_fraction", "n_c", "phi", "dl_x", "dl_y"]
POOLED_FORCE = ["C", "C_xy", "dF_y", "dF_x", "beta"]   # (the dump path's P, mu carry the kinetic stress)

def scene(D, e):
    return Scene.from_dict(scene_dict(
        dimension=D, N=150 if D == 2 else 200, contact={"e": e, "mu_p": 0.5},
        strain={"compression": 8, "preparation": 0.05, "transient": 0.0, "sampling": 0.08},
        output={"timeseries_every": 0.01, "grains_every": 0.01, "contacts_every": 0.01},
        observables=["rheology", "virial_check"]))


@pytest.fixture(scope="module", params=[(2, 1.0), (3, 1.0), (2, 0.5)], ids=["2D-undamped", "3D-undamped", "2D-damped"])
def run(request, tmp_path_factory):
    D, e = request.param
    out = tmp_path_factory.mktemp(f"insitu{D}d")
    s = scene(D, e)
    meta = run_deck(render(s, insitu=True), s, out)
    assert meta["status"] == "ok"
    return D, e, out


def virial(out):
    rows = np.loadtxt(out / "virial.txt", comments="#", ndmin=2)
    return {int(r[0]): r[1:] for r in rows}        # pxx pyy pzz pxy pxz pyz


def sigma_from_virial(p, D):
    """LAMMPS's pair virial p_ab = (1/V) sum dx_a F_b (a <= b: xx yy zz xy xz yz) is -sigma_ba
    with sigma_ab = -(1/V) sum F_a dx_b (the contact stress is not symmetric)."""
    comp = {"xx": p[0], "yy": p[1], "zz": p[2], "xy": p[3], "xz": p[4], "yz": p[5]}
    return {ab[::-1]: -v for ab, v in comp.items() if all(AXES.index(c) < D for c in ab)}


def test_per_frame_contact_sums_equal_the_dump_paths(run):
    D, e, out = run
    ins = read_records(out / "insitu.jsonl")
    dump = analyse(out / "grains.bin", out / "contacts.txt").table
    assert len(ins["step"]) >= 6
    assert np.array_equal(ins["step"], dump["step"])
    for k in GEOMETRY_KEYS:
        np.testing.assert_allclose(ins[k], dump[k], rtol=1e-12, atol=0, err_msg=k)
    assert np.all(ins["n_pairs"] > 0)
    # a sum of forces that cancel (s_Fyla = sum F_y over both contacts of each pair ~ 0) is
    # compared on the scale of its terms
    for k in ("s_Fyla", "s_Fxla"):
        assert np.all(np.abs(ins[k]) < 1e-10 * np.sqrt(ins[k + "2"] * ins["n_m"])), k
    rtol = 1e-10 if e == 1.0 else 2e-2
    for k in FORCE_KEYS + ([f"sigc_{a}{b}" for a in "xyz" for b in "xyz" if "z" in a + b] if D == 3 else []):
        scale = np.abs(dump[k]).max() if k.startswith("sigc") else np.abs(dump[k])
        assert np.all(np.abs(ins[k] - dump[k]) <= rtol * scale), k
    if e != 1.0:     # and the damping is really felt: the two differ
        assert np.abs(ins["F_mean"] / dump["F_mean"] - 1).max() > 1e-6

def test_contact_stress_equals_the_engines_virial(run):
    """Exact per frame, damped or not: the in-situ forces are the force computation's own."""
    D, e, out = run
    ins = read_records(out / "insitu.jsonl")
    vir = virial(out)
    scale = np.abs(ins["sigc_yy"]).max()
    for i, step in enumerate(ins["step"]):
        for ab, v in sigma_from_virial(vir[int(step)], D).items():
            assert abs(ins[f"sigc_{ab}"][i] - v) <= 1e-12 * scale, (step, ab)
    obs, _ = summarise_records(out / "insitu.jsonl")
    p_yy = np.mean([vir[int(s)][1] for s in ins["step"]])
    assert obs["P_yy"]["value"] == pytest.approx(p_yy, rel=1e-12)


def test_pooled_contact_observables_equal_the_dump_paths(run):
    D, e, out = run
    ins_obs, missing = summarise_records(out / "insitu.jsonl")
    t = analyse(out / "grains.bin", out / "contacts.txt").table
    dump_obs, _ = summarise(t, Context(D=D, d=float(np.mean(t["d_mean"])), rho=None, shear_rate=None))
    for k in POOLED_GEOMETRY + POOLED_FORCE:
        rel = 1e-10 if e == 1.0 or k in POOLED_GEOMETRY else 2e-2
        assert ins_obs[k]["value"] == pytest.approx(dump_obs[k]["value"], rel=rel, abs=1e-13), k
    for k in POOLED_GEOMETRY:
        assert ins_obs[k]["n_blocks"] == dump_obs[k]["n_blocks"], k
    assert "T" in missing                   # no velocities in memory: not pretended


def test_insitu_refuses_several_ranks(tmp_path):
    s = scene(2, 1.0)
    with pytest.raises(RunRefused, match="one MPI rank"):
        run_deck(render(s, insitu=True), s, tmp_path / "r", np=2)


def test_cli_run_insitu_writes_the_records_of_every_contact_frame(tmp_path):
    """`shearcell run --insitu`: the run lifecycle with the in-situ engine; the records land in
    the run folder, listed in meta.json, one per frame of the same run's contact dump."""
    import json
    import subprocess
    import yaml
    from shearcell.analysis.readers import DumpReader
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(scene(2, 0.5).data))
    r = subprocess.run(["shearcell", "run", str(path), "-o", str(tmp_path / "r"), "--insitu"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "r"
    meta = json.loads((out / "meta.json").read_text())
    assert "insitu.jsonl" in meta["files"]
    assert "shearcell.insitu" in meta["command"]
    steps = [f.step for f in DumpReader(out / "contacts.txt", "entries", dimension=2)]
    assert list(read_records(out / "insitu.jsonl")["step"]) == steps


def test_sigterm_and_resume_lose_and_double_no_insitu_frame(tmp_path):
    """A session stopped by SIGTERM (checkpoint, `quit 0`, which ends the Python engine at once:
    the records are flushed frame by frame) and resumed: the records past the checkpoint are cut
    and redone, so there is exactly one per contact frame, and the per-frame geometry still
    equals the dump's."""
    import signal
    import subprocess
    import yaml
    from test_lifecycle import checkpoint_after, wait_for
    life = scene_dict(N=200, strain={"compression": 5, "preparation": 0.2, "transient": 0.1, "sampling": 1.0},
                      output={"timeseries_every": 0.01, "grains_every": 0.05, "contacts_every": 0.05,
                              "checkpoint_every": 0.2}, observables=["rheology", "structure"])
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(life))
    rundir, cmd = tmp_path / "run", ["shearcell", "run", str(path), "-o", str(tmp_path / "run"), "--insitu"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    shear0 = render(Scene.from_dict(life)).params["steps_compress"]
    wait_for(checkpoint_after(rundir / "incomplete", shear0), 120, "a checkpoint inside the shear stage")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    import json
    meta = json.loads((rundir / "meta.json").read_text())
    assert len(meta["sessions"]) == 2 and meta["restarts"]
    ins = read_records(rundir / "insitu.jsonl")
    lines = [ln for ln in (rundir / "insitu.jsonl").read_text().splitlines() if ln.strip()]
    assert len(lines) == len(ins["step"])                    # no step twice
    dump = analyse(rundir / "grains.bin", rundir / "contacts.txt").table
    assert np.array_equal(ins["step"], dump["step"])
    for k in ("n_pairs", "Z", "V", "phi"):
        np.testing.assert_allclose(ins[k], dump[k], rtol=1e-12, atol=0, err_msg=k)
