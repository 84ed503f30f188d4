"""Contact-law conformance decks: two (or a few) grains under a scene's contact law in either engine.

Each deck is the engine's header (units, box, atom style as in its walls deck), the project's
contact-law lines for the scene (:func:`shearcell.deck.contact_law_lines`: the very lines every
production deck includes), the scene's time step, the motion commands of the case and a dump of
every step (full precision), read back with the project's DumpReader. Natural units (d = 1,
rho = 1, stress unit P); box 10 d a side, fixed boundaries (z periodic in 2D).
Used by tests/test_contact_law.py and bench/bench_contact_law.py.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np

from .analysis.readers import DumpReader
from .deck import contact_law_lines
from .engine import engine_binary, liggghts_binary, yade_binary
from .packing import write_sphere_data

BOX = 10.0


def header(engine: str, D: int) -> str:
    """Units, box and atom style of a two-grain deck (the same settings as the engines' walls decks)."""
    bnd = "f f f" if D == 3 else "f f p"
    if engine == "lammps":
        return (f"units lj\ndimension {D}\natom_style sphere\natom_modify map array\nboundary {bnd}\nnewton on\n"
                f"comm_modify vel yes\nread_data grains.data\nset group all {'density/disc' if D == 2 else 'density'} 1.0\n")
    return (f"units lj\ndimension {D}\natom_style granular\natom_modify map array\nboundary {bnd}\nnewton off\n"
            "communicate single vel yes\nread_data grains.data\n")


def run_pair(engine: str, scene, folder: Path, diameters, positions, body: str, steps: int,
             masses: dict | None = None, velocities=None, law: str | None = None, fixed=()) -> list:
    """Run two (or more) grains under the scene's contact law for ``steps`` steps and return every
    frame of the dump (steps 0..steps): columns id mass x y z vx vy vz fx fy fz omegax omegay omegaz tqx tqy tqz.

    ``body`` holds the motion commands (integrators, velocities); ``masses`` sets masses by id;
    ``velocities`` (rows vx vy vz omegax omegay omegaz) go into the data file (LIGGGHTS's ``set``
    cannot set omega); ``law`` replaces the scene's contact-law lines (only to show what another
    law does); ``fixed``: ids the YADE form holds (LAMMPS and LIGGGHTS integrate only what ``body``
    says)."""
    folder.mkdir(parents=True, exist_ok=True)
    D = scene.dimension
    pos = np.asarray(positions, float)
    if engine == "yade":
        return _run_yade(scene, folder, diameters, pos, fixed, steps, masses, velocities, law)
    zlo, zhi = (-0.5, 0.5) if D == 2 else (0.0, BOX)
    write_sphere_data(folder / "grains.data", "conformance grains", f"0 {BOX!r} xlo xhi\n0 {BOX!r} ylo yhi\n{zlo!r} {zhi!r} zlo zhi",
                      np.asarray(diameters, float), pos)
    if velocities is not None:
        rows = "\n".join(f"{i + 1} " + " ".join(repr(float(v)) for v in row) for i, row in enumerate(velocities))
        with open(folder / "grains.data", "a") as fh:
            fh.write(f"\nVelocities\n\n{rows}\n")
    cols = "id mass x y z vx vy vz fx fy fz omegax omegay omegaz tqx tqy tqz"
    lines = [header(engine, D), law if law is not None else contact_law_lines(scene, engine), f"timestep {scene.dt!r}\n"]
    for i, m in (masses or {}).items():
        lines.append(f"set atom {i} mass {m!r}\n")
    if D == 2:
        lines.append("fix plane all enforce2d\n")
    lines.append(body)
    lines.append(f"dump grains all custom 1 grains.txt {cols}\n")
    fmt = " ".join(["%d"] + ["%.17g"] * 16)
    lines.append(f'dump_modify grains format "{fmt}"\n' if engine == "liggghts"
                 else "dump_modify grains format float %.17g\n")
    lines.append(f"run {steps}\n")
    (folder / "in.pair").write_text("".join(lines))
    binary, env = engine_binary() if engine == "lammps" else liggghts_binary()
    subprocess.run([binary, "-in", "in.pair", "-log", "log.pair", "-screen", "none"], cwd=folder,
                   env=env, check=True, timeout=120)
    return list(DumpReader(folder / "grains.txt", required=("id", "x", "y", "vx", "vy", "fx", "fy")))


YADE_SCRIPT = """import math
{law}
O.periodic = False
O.dt = {dt!r}
O.materials.append(CONTACT_MATERIAL)
for i, (x, y, z, d) in enumerate({grains!r}):
    O.bodies.append(sphere((x, y, z), 0.5 * d, material=CONTACT_MATERIAL))
for i, m in {masses!r}.items():
    O.bodies[i - 1].state.mass = m
for i, row in enumerate({velocities!r}):
    O.bodies[i].state.vel = Vector3(*row[:3])
    O.bodies[i].state.angVel = Vector3(*row[3:])
for i in {fixed!r}:
    O.bodies[i - 1].state.blockedDOFs = "xyzXYZ"
HELD = {{i: Vector3(O.bodies[i - 1].state.pos) for i in {fixed!r}}}
def hold():
    for i, x in HELD.items():
        O.bodies[i - 1].state.pos = x
out = open("grains.txt", "w")
def record():
    out.write("ITEM: TIMESTEP\\n%d\\nITEM: NUMBER OF ATOMS\\n%d\\nITEM: BOX BOUNDS ff ff ff\\n0 10\\n0 10\\n0 10\\n"
              "ITEM: ATOMS id mass x y z vx vy vz fx fy fz omegax omegay omegaz tqx tqy tqz\\n" % (O.iter, len(O.bodies)))
    for b in O.bodies:
        s = b.state
        vals = [s.mass, *s.pos, *s.vel, *O.forces.f(b.id), *s.angVel, *O.forces.t(b.id)]
        out.write("%d " % (b.id + 1) + " ".join(repr(float(v)) for v in vals) + "\\n")
# forces of step n at the positions of step n (before the integrator moves them)
O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb()]), CONTACT_LOOP,
             PyRunner(command="record()", iterPeriod=1, initRun=True), NewtonIntegrator(damping=0.0),
             PyRunner(command="hold()", iterPeriod=1, initRun=True)]
O.run({steps} + 1, True)
out.close()
"""


def _run_yade(scene, folder: Path, diameters, pos, fixed, steps: int, masses, velocities, law) -> list:
    """The YADE form of :func:`run_pair`: a Python script run by ``yade -n -x``. The ``fixed`` ids
    have their degrees of freedom blocked and are put back in place after every step (YADE moves a
    blocked body with its velocity): like LAMMPS's grains without an integrator, they keep both
    their place and their velocity. Frames at steps 0..steps, forces of step n at its positions."""
    if scene.dimension != 3:
        raise ValueError("YADE decks are 3D only")
    fixed = [int(i) for i in fixed]
    grains = [(float(x), float(y), float(z), float(d)) for (x, y, z), d in zip(pos, diameters)]
    vel = [[float(v) for v in row] for row in (velocities if velocities is not None else [[0.0] * 6] * len(grains))]
    script = YADE_SCRIPT.format(law=law if law is not None else contact_law_lines(scene, "yade"), dt=scene.dt,
                                grains=grains, masses=dict(masses or {}), velocities=vel, fixed=fixed,
                                steps=steps)
    (folder / "pair.py").write_text(script)
    binary, env = yade_binary()
    res = subprocess.run([binary, "-n", "-x", "pair.py"], cwd=folder, env=env, capture_output=True, text=True,
                         timeout=300)
    (folder / "log.pair").write_text(res.stdout + res.stderr)
    if res.returncode != 0:
        raise RuntimeError(f"{folder}: yade failed ({res.returncode}): {res.stderr[-500:]}")
    return list(DumpReader(folder / "grains.txt", required=("id", "x", "y", "vx", "vy", "fx", "fy")))


V0 = 0.1                 # approach speed of the collisions, sqrt(P/rho)
DELTA0 = 1.0e-3          # overlap of the pressed pairs (F_n = 10 P d^(D-1) at kappa = 1e4)
VT = 0.1                 # tangential speed of the sliding grain, sqrt(P/rho)


def _integrator(engine: str, D: int, group: str = "all") -> str:
    return f"fix int {group} nve/sphere{' disc' if D == 2 and engine == 'lammps' else ''}\n"


def by_id(frames, col: str) -> np.ndarray:
    """A column of every frame, rows sorted by grain id (frames x grains)."""
    return np.array([f[col][np.argsort(f["id"])] for f in frames])


def ode_collision(k_n: float, gamma_n: float, m_eff: float, m_move: float, v0: float, limit: bool):
    """Reference solution of a head-on contact, independent of the engines: overlap delta with
    d(delta)/dt = v, repulsive force F = k_n delta + gamma_n m_eff v (the dashpot uses the pair's
    m_eff), clipped at 0 with ``limit`` (limit_damping); the relative motion has mass ``m_move``
    (m_eff for two free grains, the grain's own mass against a fixed wall grain).
    Returns (restitution, contact time until delta = 0)."""
    from scipy.integrate import solve_ivp

    def rhs(_t, s):
        F = k_n * s[0] + gamma_n * m_eff * s[1]
        return [s[1], -(max(F, 0.0) if limit else F) / m_move]

    def end(_t, s):
        return s[0]
    end.terminal, end.direction = True, -1
    sol = solve_ivp(rhs, (0, 10.0), [0.0, v0], events=end, rtol=1e-11, atol=1e-14, max_step=1e-4)
    return -sol.y_events[0][0][1] / v0, float(sol.t_events[0][0])


def collide(engine: str, scene, folder: Path, wall_mass: float | None = None):
    """Two unit grains meeting head on at V0 (or one grain hitting a fixed grain of mass
    ``wall_mass``, as the walls decks' wall grains): (restitution, steps with overlap, masses)."""
    D = scene.dimension
    z = 0.0 if D == 2 else 5.0
    steps = int(round(0.05 / scene.dt))
    if wall_mass is None:
        body = _integrator(engine, D)
        vel = [[V0 / 2, 0, 0, 0, 0, 0], [-V0 / 2, 0, 0, 0, 0, 0]]
        masses = None
    else:
        body = "group mover id 1\n" + _integrator(engine, D, "mover")
        vel = [[V0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]]
        masses = {2: wall_mass}
    fr = run_pair(engine, scene, folder, [1.0, 1.0], [[4.4995, 5, z], [5.5005, 5, z]], body, steps, masses,
                  velocities=vel, fixed=() if wall_mass is None else (2,))
    x, vx = by_id(fr, "x"), by_id(fr, "vx")
    overlap = x[:, 1] - x[:, 0] < 1.0
    if overlap[-1]:
        raise RuntimeError(f"{folder}: the grains are still in contact after {steps} steps")
    return (vx[-1, 1] - vx[-1, 0]) / V0, int(overlap.sum()), fr[0]["mass"]


def pressed_pair(engine: str, scene, folder: Path, steps: int, delta: float = DELTA0, v2=(0, 0, 0),
                 omega1: float = 0.0, omega2: float = 0.0, law: str | None = None) -> list:
    """Grains 1 and 2 (unit diameters) pressed along x at overlap ``delta``, never integrated: the
    contact history integrates their velocities (grain 2: ``v2``; spins about z) while the
    positions stay, so F_n = k_n delta throughout."""
    D = scene.dimension
    z = 0.0 if D == 2 else 5.0
    vel = [[0, 0, 0, 0, 0, omega1], [*v2, 0, 0, omega2]]
    return run_pair(engine, scene, folder, [1.0, 1.0], [[4.5, 5, z], [5.5 - delta, 5, z]], "", steps,
                    velocities=vel, law=law, fixed=(1, 2))


def sliding_steps(scene) -> int:
    """Steps of a tangential loading at VT: three times those the spring needs to reach the cap."""
    c = scene.contact
    return 3 * int(c.mu_p * c.k_n * DELTA0 / (c.k_t * VT * scene.dt))
