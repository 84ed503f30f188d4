"""YADE (Debian's 2023.02a) as a second engine of the Lees-Edwards geometry, 3D, for the scenes
whose contact law it gives exactly (docs/contact-laws.md), with the same pressure control.

What YADE can express: equal grains (``polydispersity.width: 0``: its normal dashpot is one
constant, not gamma_n m_eff), 3D (no disks), ``limit_damping: true`` (its normal force is never
attractive), no tangential dashpot with friction (it caps only the spring, as LIGGGHTS); and in
the sheared periodic cell elastic grains only (e = 1): its spring-dashpot law gets the
Lees-Edwards image velocity's sign wrong, its spring-only law (CundallStrack) does not.
:func:`yade_refusals` names each field that breaks one of these. The pressure control is the
LAMMPS decks' own (control 'barostat' or 'nph': fix nph's equation for L_y with 'mtk no', on the
total P_yy, acting every barostat_every steps with the same mass), integrated in the deck; the
compression uses the same equation on the mean pressure, isotropic. Control 'rate' is refused.

The deck (decks/yade/shear.py.j2) starts from the project's initial packing of the scene's seed
(grains.json), and writes grains.txt and contacts.txt in the project's text dump format (LAMMPS
dump custom / local columns, triclinic box header), read by the same DumpReader and analysed by
the same :func:`shearcell.analysis.driver.analyse`; stress.txt holds YADE's own contact stress
tensor at each dumped step (tension positive). Natural units (d = 1, rho = 1, stress unit P).
"""
from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path

from .analysis.errors import ShearcellError
from .deck import _environment, deck_parameters
from .engine import supervise, yade_binary
from .packing import make_packing
from .scene import Scene

class YadeRefusal(ShearcellError, ValueError):
    """A scene whose contact law or geometry YADE cannot give exactly."""


def yade_refusals(scene: Scene) -> list[str]:
    """Why YADE cannot run the scene exactly (each names the field); empty if it can."""
    c = scene.data["contact"]
    src = scene.source
    out = []
    if scene.geometry != "lees-edwards":
        out.append(f"{src}: field 'geometry' = {scene.geometry!r}: the YADE deck is Lees-Edwards only")
    if scene.dimension != 3:
        out.append(f"{src}: field 'dimension' = 2: YADE has spheres only (no disk inertia or disk masses)")
    if scene.width > 0:
        out.append(f"{src}: field 'polydispersity.width' = {scene.width:g}: YADE's normal dashpot is one constant for "
                   "every pair, not gamma_n m_eff (two of the smallest grains rebound with e = 0.44 in YADE against "
                   "0.64 in LAMMPS at e = 0.5: bench/results/contact_laws.json), and its spring-only law's k_n depends "
                   "on the radii, so only equal grains get the scene's law; set polydispersity.width: 0")
    if not c["limit_damping"] and c["e"] < 1:
        out.append(f"{src}: field 'contact.limit_damping' = false: YADE's normal force is never attractive "
                   "(it gives limit_damping: true only)")
    if float(c["mu_p"]) > 0 and float(c["gammat_over_gamman"]) > 0:
        out.append(f"{src}: field 'contact.gammat_over_gamman' = {c['gammat_over_gamman']:g}: YADE caps only the "
                   "tangential spring at mu_p |F_n| and adds the dashpot below the cap (LAMMPS caps the sum); "
                   "set contact.gammat_over_gamman: 0")
    if scene.geometry == "lees-edwards" and c["e"] < 1:
        out.append(f"{src}: field 'contact.e' = {c['e']:g}: YADE 2023.02a's only linear spring-dashpot law "
                   "(Law2_ScGeom_ViscElPhys_Basic) adds the Lees-Edwards image velocity with the wrong sign: a "
                   "contact across the sheared boundary slides at v_1 - v_2 + gamma_dot L_y instead of - gamma_dot "
                   "L_y (measured, tests/test_yade.py); its spring-only law (CundallStrack) is right, so the YADE "
                   "deck takes elastic grains only; set contact.e: 1")
    if scene.protocol == "pressure" and scene.data["loading"].get("control", "barostat") == "rate":
        out.append(f"{src}: field 'loading.control' = 'rate': the YADE deck integrates the barostat's equation "
                   "(control 'barostat' or 'nph'), not fix deform/pressure's rate control")
    if scene.protocol != "pressure":
        out.append(f"{src}: field 'loading.protocol' = {scene.protocol!r}: the YADE deck holds P_yy (protocol "
                   "'pressure') only")
    return out


def yade_version() -> str:
    binary, env = yade_binary()
    out = subprocess.run([binary, "--version"], capture_output=True, text=True, env=env, timeout=300)
    lines = out.stdout.strip().splitlines()
    return lines[-1].strip() if lines else "Yade (unknown version)"


def render_yade(scene: Scene, version: str = "2023.02a", force: bool = False) -> str:
    """The YADE deck of a scene (refused with :class:`YadeRefusal` if YADE cannot give it, unless
    ``force``: only to measure what a refused law gives, bench/bench_yade.py)."""
    problems = yade_refusals(scene)
    if problems and not force:
        raise YadeRefusal("; ".join(problems))
    p = deck_parameters(scene)
    p.update(yade_version=version)
    return _environment("yade").get_template("shear.py.j2").render(**p)


def run_yade(scene: Scene, folder: str | Path, version: str | None = None, force: bool = False) -> dict:
    """Render, write grains.json and run the YADE deck in ``folder``; returns yade.json's record
    (CPU seconds, steps, atoms, version) and the deck parameters the analysis needs."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    version = version or yade_version()
    text = render_yade(scene, version, force)
    (folder / "in.shear.py").write_text(text)
    pk = make_packing(scene.N, 3, scene.d_min, scene.d_max, scene.mean_grain_volume, int(scene.data["seed"]))
    tmp = folder / "grains.json.tmp"
    tmp.write_text(json.dumps({"L0": pk.L0, "grains": [[*map(float, x), float(d)]
                                                      for x, d in zip(pk.positions, pk.diameters)]}))
    tmp.replace(folder / "grains.json")
    binary, env = yade_binary()
    (folder / "log.yade").unlink(missing_ok=True)
    # supervised as every engine is: it dies with this process (PR_SET_PDEATHSIG), and a stop
    # signal kills it at once (its deck cannot see a stop request, as LIGGGHTS's)
    out = supervise([binary, "-n", "-x", "in.shear.py"], folder, folder / "log.yade", env=env, grace=0.0)
    if out.stop_signal:
        raise ShearcellError(f"{folder}: yade was stopped by {signal.Signals(out.stop_signal).name} "
                             "(it writes no checkpoint: run it again)")
    if out.returncode != 0 or not (folder / "yade.json").exists():
        raise ShearcellError(f"{folder}: yade stopped with status {out.returncode} (see {folder / 'log.yade'})")
    info = json.loads((folder / "yade.json").read_text())
    p = deck_parameters(scene)
    info.update(steps_compress=p["steps_compress"], dt=scene.dt, gamma_dot=scene.gamma_dot,
                sampling_start_strain=float(scene.data["strain"]["preparation"]) + float(scene.data["strain"]["transient"]))
    return info


def analyse_yade(folder: str | Path, info: dict):
    """The project's analysis of a YADE run's dumps (the imposed rate, the sampling window)."""
    from .analysis.driver import analyse
    folder = Path(folder)
    step0, dt, gd, lo = info["steps_compress"], info["dt"], info["gamma_dot"], info["sampling_start_strain"]
    return analyse(folder / "grains.txt", folder / "contacts.txt", shear_rate=gd, dimension=3,
                   strain_of_step=lambda s: (s - step0) * dt * gd,
                   keep_step=lambda s: (s - step0) * dt * gd >= lo - 1e-9, name=folder.name)
