"""The one reader of LAMMPS's timing lines, on a log the engine itself wrote."""
from __future__ import annotations

import re
import subprocess

import pytest

from shearcell.analysis.lammps_log import last_loop, loops
from shearcell.engine import engine_binary


def test_every_run_command_is_one_loop_with_its_steps_atoms_and_sections(tmp_path):
    log = tmp_path / "log.lammps"
    (tmp_path / "in.lj").write_text("""
units lj
lattice fcc 0.8442
region box block 0 4 0 4 0 4
create_box 1 box
create_atoms 1 box
mass 1 1.0
velocity all create 1.0 87287 loop geom
pair_style lj/cut 2.5
pair_coeff 1 1 1.0 1.0 2.5
fix 1 all nve
run 30
run 20
""")
    lmp, env = engine_binary()
    subprocess.run([lmp, "-in", "in.lj", "-log", str(log), "-screen", "none"], cwd=tmp_path, env=env, check=True)
    text = log.read_text()
    found = loops(text)
    assert [(lp.steps, lp.atoms, lp.procs) for lp in found] == [(30, 256, 1), (20, 256, 1)]
    # the same numbers as the lines themselves, read independently
    raw = re.findall(r"Loop time of (\S+) on", text)
    assert [lp.seconds for lp in found] == [float(x) for x in raw]
    assert all(lp.cpu_share is not None and 0 < lp.cpu_share <= 1 for lp in found)
    assert loops("Loop time of 5 on 2 procs for 100 steps with 300 atoms\n")[0].cpu_seconds == 0.0   # cut short
    assert found[-1].section("Pair") > 0 and set(found[-1].sections) >= {"Pair", "Neigh", "Comm", "Other"}
    assert last_loop(text).steps == 20


def test_a_log_without_a_loop_says_so():
    assert loops("LAMMPS (22 Jul 2025)\nERROR: something\n") == []
    with pytest.raises(ValueError, match="no 'Loop time' line"):
        last_loop("")
