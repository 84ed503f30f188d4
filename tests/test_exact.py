"""The analysis is exact against LAMMPS: contact stress = virial, force balance, setup steps."""
import re
import subprocess

import numpy as np
import pytest

from shearcell.analysis.observables import (contact_stress, contacts, grains_from_frame,
                                            interactions_from_frame, stress_from_contacts)
from shearcell.analysis.readers import DumpReader
from shearcell.deck import render
from shearcell.engine import find_executable
from shearcell.run import run_deck
from shearcell.scene import Scene

from conftest import scene_dict

OBS = ["rheology", "accelerations", "virial_check"]


def exact_scene(D, e=1.0):
    """Undamped (e = 1) frictional shear at controlled P: every force is a pair force."""
    return Scene.from_dict(scene_dict(
        dimension=D, N=150 if D == 2 else 250, contact={"e": e, "mu_p": 0.5},
        strain={"compression": 8, "preparation": 0.05, "transient": 0.0, "sampling": 0.06},
        output={"timeseries_every": 0.01, "grains_every": 0.01, "contacts_every": 0.01},
        observables=OBS))


@pytest.fixture(scope="module", params=[(2, 1), (2, 2), (3, 1), (3, 2)], ids=lambda p: f"{p[0]}D-np{p[1]}")
def undamped(request, tmp_path_factory):
    D, np_ = request.param
    out = tmp_path_factory.mktemp(f"undamped{D}d{np_}")
    s = exact_scene(D)
    run_deck(render(s), s, out, np=np_)
    return D, np_, out


def read_virial(path):
    rows = np.loadtxt(path, comments="#", ndmin=2)
    return {int(r[0]): r[1:] for r in rows}  # step -> pxx pyy pzz pxy pxz pyz


def pairs_of(out, D):
    grains = DumpReader(out / "grains.bin", "atoms", dimension=D)
    cons = DumpReader(out / "contacts.txt", "entries", dimension=D)
    return list(zip(grains, cons))


def test_contact_stress_equals_lammps_virial(undamped):
    D, np_, out = undamped
    virial = read_virial(out / "virial.txt")
    frames = pairs_of(out, D)
    assert len(frames) >= 5
    worst, n_pairs = 0.0, 0
    for gf, cf in frames:
        assert gf.step == cf.step
        g = grains_from_frame(gf)
        it = interactions_from_frame(cf, g.box)
        n_pairs += it.n
        sig = contact_stress(it, g.box.volume)
        sig_l = stress_from_contacts(contacts(g, it), g.box.volume)   # from branch vectors
        p = virial[gf.step]
        # LAMMPS: p_ab = (1/V) sum (x_i - x_j)_a F_b, so sigma_ab = -p_ba
        lammps = {(0, 0): p[0], (1, 1): p[1], (0, 1): p[3]}     # keyed by p's indices
        if D == 3:
            lammps.update({(2, 2): p[2], (0, 2): p[4], (1, 2): p[5]})
        scale = abs(p[0]) + abs(p[1])
        for (a, b), pab in lammps.items():
            worst = max(worst, abs(sig[b, a] + pab) / scale, abs(sig_l[b, a] + pab) / scale)
    assert worst < 1e-10, worst
    assert n_pairs > 50
    if np_ == 2:
        assert "on 2 procs" in (out / "log.lammps").read_text()


def test_contact_forces_sum_to_dumped_grain_forces(undamped):
    D, _, out = undamped
    worst, scale = 0.0, 0.0
    for gf, cf in pairs_of(out, D):
        g = grains_from_frame(gf)
        it = interactions_from_frame(cf, g.box)
        total = np.zeros_like(g.f)
        np.add.at(total, g.row_of_id[it.i_id], it.F)
        np.add.at(total, g.row_of_id[it.j_id], -it.F)
        scale = max(scale, np.abs(g.f).max())
        worst = max(worst, np.abs(total - g.f).max())
    assert worst / scale < 1e-10, (worst, scale)


SETUP_DECK = """
read_restart    final.restart
comm_modify     vel yes
neighbor        0.2 bin
neigh_modify    every 1 delay 0 check yes
fix             plane all enforce2d
fix             integrate all nve/sphere disc
fix             shear_setup all deform 1 xy erate {gdot} remap v flip yes
compute         pair all pair/local dx dy fx fy p1 p2 cutoff radius
compute         ids all property/local patom1 patom2 cutoff radius
compute         pv all pressure NULL virial
dump            c all local 1 setup_contacts.txt c_ids[1] c_ids[2] c_pair[*]
dump_modify     c format float %.17g colname 1 id1 colname 2 id2 colname 3 dx colname 4 dy &
                colname 5 fnx colname 6 fny colname 7 ftx colname 8 fty
thermo_style    custom step vol c_pv[1] c_pv[2] c_pv[4]
thermo_modify   format float %.17g norm no
thermo          1
run             1
"""


def test_damped_run_is_exact_at_a_run_setup_step(tmp_path):
    """Damped contacts: exact at the setup of a 'run 1' under 'xy erate' (docs/engine-facts.md), and off
    by about 0.1 % at an ordinary step, because pair/local re-evaluates the damping force."""
    s = exact_scene(2, e=0.5)
    run_deck(render(s), s, tmp_path)
    (tmp_path / "in.setup").write_text(SETUP_DECK.format(gdot=s.gamma_dot))
    subprocess.run([find_executable("lmp"), "-in", "in.setup", "-log", "log.setup", "-screen", "none"],
                   cwd=tmp_path, check=True)
    log = (tmp_path / "log.setup").read_text()
    thermo = {int(m.group(1)): np.array(m.group(2).split(), float) for m in
              re.finditer(r"^\s+(\d+)\s+((?:\S+\s+){3}\S+)\s*$", log, re.M)}
    errors = {}
    for cf in DumpReader(tmp_path / "setup_contacts.txt", "entries", dimension=2):
        vol, pxx, pyy, pxy = thermo[cf.step]
        sig = contact_stress(interactions_from_frame(cf), vol)
        errors[cf.step] = max(abs(sig[0, 0] + pxx), abs(sig[1, 1] + pyy), abs(sig[1, 0] + pxy)) / (pxx + pyy)
    first, second = sorted(errors)
    assert errors[first] < 1e-10
    assert 1e-6 < errors[second] < 1e-2
