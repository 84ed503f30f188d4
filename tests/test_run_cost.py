"""A run's CPU is the CPU of every rank: the engine's own timing in its log ('Loop time' x procs x
'CPU use'), checked here against what the operating system counted for mpirun's ranks (an
independent measure: they are descendants of `shearcell run`)."""
from shearcell.run import cpu_seconds_in_log, run_scene
from shearcell.scene import Scene

from conftest import scene_dict

COST = scene_dict(N=200, strain={"compression": 5, "preparation": 0.2, "transient": 0.0, "sampling": 0.4},
                  output={"timeseries_every": 0.01, "grains_every": 0.1, "contacts_every": 0.1},
                  observables=["rheology"])

LOG = """\
Loop time of 127.504 on 2 procs for 15636 steps with 300 atoms

Performance: 1.0 tau/day
12.4% CPU use with 2 MPI tasks x 1 OpenMP threads
...
Loop time of 78.2676 on 2 procs for 14964 steps with 300 atoms
10.5% CPU use with 2 MPI tasks x 1 OpenMP threads
Loop time of 5 on 2 procs for 100 steps with 300 atoms
"""


def test_cpu_in_the_log_is_loop_time_times_procs_times_cpu_use():
    # the last loop has no CPU line (the engine was killed): not counted
    assert abs(cpu_seconds_in_log(LOG) - (127.504 * 2 * 0.124 + 78.2676 * 2 * 0.105)) < 1e-9


def test_two_ranks_cost_what_the_system_counted(tmp_path):
    meta = run_scene(Scene.from_dict(COST), tmp_path / "run", np=2)
    (s,) = meta["sessions"]
    assert s["launcher"] == "mpirun" and s["mpi_ranks_in_log"] == 2
    log, children = s["cpu_seconds_log"], s["cpu_seconds_children"]
    # both measure the CPU of both ranks; the system's also counts setup outside the run loops
    assert 0.7 * children - 1.0 <= log <= children + 0.5, (log, children, s["wall_seconds"])
    assert meta["cpu_seconds"] == sum(x["cpu_seconds"] for x in meta["sessions"]) == max(log, children)
    # never more than every rank busy all the time
    assert meta["cpu_seconds"] <= 2 * meta["wall_seconds"] * 1.02 + 0.5
