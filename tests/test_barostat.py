"""fix pyy/barostat (the project's LAMMPS plugin): its equations exactly, across a restart and on
two ranks, and the P_yy it holds in a sheared packing against LAMMPS's own fix nph."""
from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

from shearcell.analysis.timeseries import read_timeseries
from shearcell.analysis.readers import DumpReader
from shearcell.engine import engine_binary, launch_prefix
from shearcell.packing import make_packing
from shearcell.plugin import install
from shearcell.run import run_scene
from shearcell.scene import Scene

from conftest import scene_dict

N_EVERY, P, PDAMP, PTEMP = 7, 1.0, 40.0, 0.5

HEAD = """units lj
dimension 2
atom_style sphere
boundary p p p
{read}
pair_style gran/hooke 1000 0 0 0 0 0
pair_coeff * *
neighbor 0.2 bin
comm_modify vel yes
timestep 0.002
fix integrate all nve/sphere disc
fix plane all enforce2d
fix shear all deform 1 xy erate 0.01 remap v flip yes
plugin load ./shearcell_pyy.so
fix baro all pyy/barostat {N} {P} {Pdamp} {Ptemp}
fix out all print {N} "$(step) $(lx:%.17g) $(ly:%.17g) $(f_baro:%.17g)" append box.txt screen no
dump grains all custom {N} grains.{session}.txt id x y
dump_modify grains format float %.17g sort id
"""


def _deck(session: int, read: str) -> str:
    return HEAD.format(read=read, N=N_EVERY, P=P, Pdamp=PDAMP, Ptemp=PTEMP, session=session)


def _lmp(folder, deck: str, np_: int = 1, ok: bool = True) -> str:
    """Run ``deck`` in ``folder``; its log (``ok``: the run must succeed, else it must fail)."""
    (folder / "in.test").write_text(deck)
    lmp, env = engine_binary()
    r = subprocess.run([*launch_prefix(np_, "auto" if np_ > 1 else "serial"), lmp, "-in", "in.test",
                        "-log", "log.lammps", "-screen", "none", "-nocite"],
                       cwd=folder, env=env, capture_output=True, text=True, timeout=300)
    log = (folder / "log.lammps").read_text(errors="replace")
    assert (r.returncode == 0) == ok, log[-2000:] + r.stderr[-2000:]
    return log


def _free_grains(folder, n: int = 64):
    """Grains at rest, far apart (no contact): P_yy = 0 exactly, so the box only shrinks."""
    pk = make_packing(n, 2, 0.9, 1.1, math.pi / 4, seed=5)
    pk.write_data(folder / "grains.data")
    install(folder)
    return n


def _boxes(folder):
    rows = np.loadtxt(folder / "box.txt", ndmin=2)
    # fix print also writes at each run's setup: the start box (step 0) and, after a restart, the
    # box the restart holds (the same line again)
    keep = [i for i in range(len(rows)) if rows[i, 0] > 0 and rows[i, 0] not in rows[:i, 0]]
    rows = rows[keep]
    return rows[:, 0].astype(int), rows[:, 1], rows[:, 2], rows[:, 3]


def _expected(n_atoms: int, lx: float, ly0: float, k: int):
    """The fix's equations with P_yy = 0, as printed at the end of each acting step k N: the box
    before that step's dilation (it comes at the next step, before the forces) and eps' after
    eps' += Dt (0 - P) V / W."""
    W = (n_atoms + 1) * PTEMP * PDAMP ** 2
    Dt = N_EVERY * 0.002
    eps, ly, out = 0.0, ly0, []
    for _ in range(k):
        eps += Dt * (0.0 - P) * lx * ly / W
        out.append((ly, eps))
        ly *= math.exp(eps * Dt)
    return np.array(out)


def _frames(path):
    """{step: (x, y, (ylo, yhi))} of a text dump sorted by id (the project's reader)."""
    out = {}
    for f in DumpReader(path, "atoms"):
        order = np.argsort(f.columns["id"])
        out[f.step] = (f.columns["x"][order], f.columns["y"][order], (f.box.ylo, f.box.ylo + f.box.ly))
    return out


def test_the_box_follows_the_barostat_equation_and_the_grains_dilate_affinely(tmp_path):
    n = _free_grains(tmp_path)
    _lmp(tmp_path, _deck(1, "read_data grains.data\nchange_box all triclinic") + f"run {40 * N_EVERY}\n")
    steps, lx, ly, eps = _boxes(tmp_path)
    assert list(steps) == [N_EVERY * (k + 1) for k in range(40)]
    ylo, yhi = next(tuple(map(float, line.split()[:2])) for line in (tmp_path / "grains.data").read_text().splitlines()
                    if line.endswith("ylo yhi"))
    ly0 = yhi - ylo
    exp = _expected(n, lx[0], ly0, 40)
    assert np.allclose(ly, exp[:, 0], rtol=1e-13, atol=0) and np.allclose(eps, exp[:, 1], rtol=1e-12, atol=0)
    assert ly[-1] < ly0 * (1 - 5e-4)                   # it moved measurably
    # x untouched; y dilated about the box centre: fractional y the same in every frame
    frames = _frames(tmp_path / "grains.1.txt")
    x0, y0, (lo0, hi0) = frames[min(frames)]
    for step, (x, y, (lo, hi)) in frames.items():
        assert np.array_equal(x, x0)
        assert np.allclose((y - lo) / (hi - lo), (y0 - lo0) / (hi0 - lo0), rtol=0, atol=1e-12), step


def test_the_box_rate_survives_a_restart_and_two_ranks_give_the_serial_box(tmp_path):
    ref = tmp_path / "ref"; ref.mkdir()
    _free_grains(ref)
    _lmp(ref, _deck(1, "read_data grains.data\nchange_box all triclinic") + f"run {40 * N_EVERY}\n")
    part = tmp_path / "restarted"; part.mkdir()
    _free_grains(part)
    _lmp(part, _deck(1, "read_data grains.data\nchange_box all triclinic") + f"run {20 * N_EVERY}\nwrite_restart r.restart\n")
    _lmp(part, _deck(2, "read_restart r.restart") + f"run {20 * N_EVERY}\n")
    s_ref, _, ly_ref, eps_ref = _boxes(ref)
    s, _, ly, eps = _boxes(part)
    assert list(s) == list(s_ref)
    # the box rate eps' comes back from the restart file: the box goes on exactly
    assert np.allclose(ly, ly_ref, rtol=1e-14, atol=0) and np.allclose(eps, eps_ref, rtol=1e-13, atol=0)
    two = tmp_path / "two"; two.mkdir()
    _free_grains(two)
    _lmp(two, _deck(1, "read_data grains.data\nchange_box all triclinic") + f"run {40 * N_EVERY}\n", np_=2)
    _, _, ly2, eps2 = _boxes(two)
    assert np.allclose(ly2, ly_ref, rtol=1e-14, atol=0) and np.allclose(eps2, eps_ref, rtol=1e-13, atol=0)


def test_a_bad_barostat_command_is_a_clear_engine_error(tmp_path):
    _free_grains(tmp_path)
    log = _lmp(tmp_path, _deck(1, "read_data grains.data\nchange_box all triclinic")
               .replace(f"pyy/barostat {N_EVERY}", "pyy/barostat 0") + "run 10\n", ok=False)
    assert "fix pyy/barostat: N must be a positive integer" in log


@pytest.mark.slow
def test_the_every_n_barostat_holds_p_yy_like_fix_nph_in_a_sheared_packing(tmp_path):
    base = scene_dict(N=400, loading={"protocol": "pressure", "I": 0.1},
                      strain={"compression": 20, "preparation": 1, "transient": 1, "sampling": 4},
                      output={"timeseries_every": 0.01})
    stats = {}
    for control in ("barostat", "nph"):
        d = {**base, "loading": {**base["loading"], "control": control}}
        sc = Scene.from_dict(d)
        out = tmp_path / control
        run_scene(sc, out)
        text = (out / "in.shear").read_text()
        ts = read_timeseries(out / "timeseries.txt").window(2.0)
        blocks = np.array_split(np.asarray(ts["Pyy"]), 10)
        phi_blocks = np.array_split(np.asarray(ts["phi"]), 10)
        stats[control] = dict(P=np.mean(ts["Pyy"]), P_se=np.std([b.mean() for b in blocks]) / 3,
                              phi=np.mean(ts["phi"]), phi_se=np.std([b.mean() for b in phi_blocks]) / 3,
                              std=np.std(ts["Pyy"]), rate=ts.true_shear_rate() / sc.gamma_dot - 1, text=text)
    b, n = stats["barostat"], stats["nph"]
    every = int(b["text"].split("pyy/barostat ")[1].split()[0])
    assert every > 1 and "nph/sphere y" not in b["text"] and "pyy/barostat" not in n["text"]
    for s in (b, n):
        assert abs(s["P"] - 1.0) < max(0.02, 4 * s["P_se"]) and abs(s["rate"]) < 1e-3
    assert abs(b["phi"] - n["phi"]) < 4 * math.hypot(b["phi_se"], n["phi_se"]) + 1e-3
    # the fluctuations it leaves are those of fix nph (within a third), not a ringing box
    assert b["std"] < 1.35 * n["std"]
