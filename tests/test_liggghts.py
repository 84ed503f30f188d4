"""LIGGGHTS (Debian's liggghts, installed by scripts/install-liggghts.sh from make test): installed
and idempotent, its contact dump read by the project's readers with the project's stress signs,
and its 2D moment of inertia measured against LAMMPS's disk and sphere."""
from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from shearcell.analysis.observables import (contact_stress, contacts, convention_defect, grains_from_frame,
                                            interactions_from_frame, stress_from_contacts)
from shearcell.analysis.readers import DumpReader
from shearcell.analysis.walls import contact_reader
from shearcell.engine import engine_binary, liggghts_binary

REPO = Path(__file__).resolve().parents[1]
KN, KT = 1.0e4, 2857.0


def test_install_script_is_idempotent_and_quiet():
    assert shutil.which("liggghts"), "make test runs scripts/install-liggghts.sh first"
    out = subprocess.run(["bash", str(REPO / "scripts" / "install-liggghts.sh")], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout == "" and out.stderr == ""


def _run(binary: str, env: dict, deck: str, folder: Path) -> str:
    (folder / "in.test").write_text(deck)
    subprocess.run([binary, "-in", "in.test", "-log", "log.test", "-screen", "none"], cwd=folder, env=env,
                   check=True, timeout=60)
    return (folder / "log.test").read_text()


DATA = """hand-built contacts

{n} atoms
1 atom types

0 10 xlo xhi
0 10 ylo yhi
-0.5 0.5 zlo zhi

Atoms

{rows}
"""

LIGGGHTS_HEAD = """units lj
dimension 2
atom_style granular
atom_modify map array
boundary p f p
newton off
communicate single vel yes
read_data grains.data
pair_style gran model hooke/stiffness tangential history
pair_coeff * *
fix k_n all property/global kn peratomtypepair 1 {kn}
fix k_t all property/global kt peratomtypepair 1 {kt}
fix g_n all property/global gamman peratomtypepair 1 0
fix g_t all property/global gammat peratomtypepair 1 0
fix mu all property/global coefficientFriction peratomtypepair 1 0.5
fix plane all enforce2d
timestep 0.0001
"""


def test_hand_built_contacts_in_liggghts_give_the_project_stress_signs(tmp_path):
    """Two pressed pairs (one across the periodic x boundary), sheared a little so that the
    tangential force is not zero: the stress rebuilt from LIGGGHTS's contact dump and the grain
    dump's positions equals -(1/V) sum f_i (x_i - x_j) from the grains' own total forces, and a
    pressed pair is compressive (sigma_xx, sigma_yy < 0: tension positive)."""
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    rows = [(1, 5.0, 5.0), (2, 5.0 + 0.97 * c, 5.0 + 0.97 * s),
            (3, 9.8, 2.0), (4, 9.8 + 0.95 - 10.0, 2.1)]      # 4 sits across x = 0 from 3
    (tmp_path / "grains.data").write_text(DATA.format(
        n=4, rows="\n".join(f"{i} 1 1.0 1 {x!r} {y!r} 0" for i, x, y in rows)))
    deck = LIGGGHTS_HEAD.format(kn=KN, kt=KT) + """
fix integrate all nve/sphere
velocity all set 0 0 0
set atom 2 vx 0.3
set atom 4 vy -0.2
compute pair_gran all pair/gran/local id force_normal force_tangential
dump grains all custom 20 grains.txt id radius mass x y vx vy fx fy
dump_modify grains format "%d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g"
dump contacts all local 20 contacts.txt c_pair_gran[1] c_pair_gran[2] c_pair_gran[3] c_pair_gran[4] c_pair_gran[5] c_pair_gran[6] c_pair_gran[7] c_pair_gran[8] c_pair_gran[9]
dump_modify contacts format "%.0f %.0f %.0f %.17g %.17g %.17g %.17g %.17g %.17g"
run 20
"""
    _run(*liggghts_binary(), deck, tmp_path)
    gf = list(DumpReader(tmp_path / "grains.txt", required=("id", "x", "y", "fx", "fy")))[-1]
    cf = list(contact_reader(tmp_path / "contacts.txt", "liggghts"))[-1]
    assert cf.step == gf.step == 20 and len(cf) == 2
    g = grains_from_frame(gf)
    it = interactions_from_frame(cf, gf.box, g)
    assert convention_defect(it, g) is None
    assert np.abs(it.F - it.Fn).max() > 1e-3          # a tangential force is there
    V = gf.box.volume
    sigma = stress_from_contacts(contacts(g, it), V)
    assert sigma == pytest.approx(contact_stress(it, V), abs=1e-12)
    # independent: the grains' total forces (an isolated pair: the force on 1 is its contact force)
    expected = np.zeros((2, 2))
    for i, j in ((1, 2), (3, 4)):
        ri, rj = g.row_of_id[i], g.row_of_id[j]
        dx = g.x[ri] - g.x[rj]
        dx[0] -= 10.0 * round(dx[0] / 10.0)
        expected -= np.outer(g.f[ri], dx) / V
    assert sigma == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert sigma[0, 0] < 0 and sigma[1, 1] < 0


INERTIA_DATA = DATA.format(n=2, rows="1 1 1.0 1 5 5 0\n2 1 1.0 1 5 5.99 0")


def _spin_ratio(dump: Path) -> float:
    """omega r / (v0 - v) of the sliding grain: m r_c r / I (r_c the lever arm, r - delta/2)."""
    last = dump.read_text().strip().splitlines()[-1].split()
    vx, wz = float(last[1]), float(last[2])
    return -wz * 0.5 / (vx - 0.1)


def test_liggghts_2d_grains_have_disk_inertia(tmp_path):
    """A grain sliding on a fixed one under friction: omega r / dv = m r_c r / I is 2 (r_c / r)
    for a disk and 2.5 (r_c / r) for a sphere. LIGGGHTS's value is LAMMPS's disk value."""
    moves = "group mover id 2\nvelocity mover set 0.1 0 0\n"
    dump = "dump d all custom 50 {name} id vx omegaz\nrun 50\n"
    (tmp_path / "grains.data").write_text(INERTIA_DATA)
    _run(*liggghts_binary(), LIGGGHTS_HEAD.format(kn=KN, kt=KT) + moves + "fix int mover nve/sphere\n"
         + dump.format(name="lig.txt"), tmp_path)
    lammps_head = ("units lj\ndimension 2\natom_style sphere\natom_modify map array\nboundary f f p\n"
                   "comm_modify vel yes\nread_data grains.data\nset group all density/disc 1.0\n"
                   f"pair_style gran/hooke/history {KN} {KT} 0 0 0.5 1\npair_coeff * *\n"
                   "fix plane all enforce2d\ntimestep 0.0001\n")
    for name, disc in (("disk.txt", " disc"), ("sphere.txt", "")):
        _run(*engine_binary(), lammps_head + moves + f"fix int mover nve/sphere{disc}\n" + dump.format(name=name),
             tmp_path)
    lig, disk, sphere = (_spin_ratio(tmp_path / n) for n in ("lig.txt", "disk.txt", "sphere.txt"))
    assert sphere / disk == pytest.approx(1.25, rel=1e-3)
    assert lig == pytest.approx(disk, rel=0.02)
    assert abs(lig - sphere) > 0.2 * disk
