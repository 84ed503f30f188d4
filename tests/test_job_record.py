"""scripts/job_record.py on a hand-built cluster folder: SLURM's job-completion lines, Snakemake's
job logs and run folders (one complete after a resume, one still running) give each run's jobs,
states, wall time and resumes exactly."""
import json
import sys

import yaml

from conftest import REPO, SMALL
from shearcell.plan import job_resources
from shearcell.scene import Scene

sys.path.insert(0, str(REPO / "scripts"))
import job_record  # noqa: E402

# the format SLURM 22.05's jobcomp/filetxt writes (a line copied from a real cluster, ids and times changed)
LINE = ("JobId={id} UserId=root(0) GroupId=root(0) Name=c80ce76c-6bf4-42e5-b2d3-c8e8574f86a5 JobState={state} "
        "Partition=paper TimeLimit={limit} StartTime={start} EndTime={end} NodeList=vm NodeCnt=1 ProcCnt=1 "
        "WorkDir=/root/shearcell-paper ReservationName= Tres=cpu=1,mem=458M,node=1,billing=1 Account= QOS= WcKey= "
        "Cluster=unknown SubmitTime={start} EligibleTime={start} DerivedExitCode={code}:0 ExitCode={code}:0 ")
RULE = "simulate_timeseries_final_grains_contacts"


def session(n, outcome, resumed, wall, cpu):
    return {"session": n, "outcome": outcome, "resumed_from_step": resumed, "walltime_seconds": 1128,
            "wall_seconds": wall, "cpu_seconds": cpu, "launcher": "serial", "mpi_ranks": 1}


def test_jobs_and_runs_from_slurm_logs_and_run_folders(tmp_path):
    root = tmp_path
    (root / "cluster").mkdir()
    (root / "cluster" / "jobcomp.txt").write_text("\n".join([
        LINE.format(id=1, state="FAILED", limit=19, start="2026-12-21T13:36:48", end="2026-12-21T13:54:05", code=1),
        LINE.format(id=3, state="COMPLETED", limit=19, start="2026-12-21T13:54:11", end="2026-12-21T14:03:11", code=0),
        LINE.format(id=4, state="COMPLETED", limit=10, start="2026-12-21T14:03:20", end="2026-12-21T14:04:00", code=0),
        LINE.format(id=2, state="CANCELLED", limit=30, start="2026-12-21T13:36:48", end="2026-12-21T13:55:44", code=0),
        # no job log (the plugin deleted it): p-c's simulate job, by its limit and its session's start;
        # an analysis job at the same time (another limit) stays unnamed
        LINE.format(id=5, state="COMPLETED", limit="{limit_c}", start="2026-12-21T14:44:57", end="2026-12-21T14:51:37",
                    code=0),
        LINE.format(id=6, state="COMPLETED", limit=1, start="2026-12-21T14:44:57", end="2026-12-21T14:51:37", code=0),
    ]) + "\n")
    for jid, rule, run in ((1, RULE, "p-a"), (3, RULE, "p-a"), (4, "analyse", "p-a"), (2, RULE, "p-b")):
        d = root / ".snakemake" / "slurm_logs" / f"rule_{rule}" / run
        d.mkdir(parents=True, exist_ok=True)
        (d / f"{jid}.log").write_text("log\n")
    a = root / "results" / "p" / "runs" / "p-a"
    a.mkdir(parents=True)
    (a / "meta.json").write_text(json.dumps({
        "status": "ok", "derived": {"step_end": 938151}, "restarts": [387343],
        "sessions": [session(1, "interrupted", None, 1008.5, 175.5), session(2, "done", 387343, 500.0, 90.0)]}))
    (a / "summary.json").write_text("{}")
    b = root / "results" / "p" / "runs" / "p-b" / "incomplete"
    b.mkdir(parents=True)
    (b / "meta.json").write_text(json.dumps({
        "status": "interrupted", "derived": {"step_end": 2251561},
        "sessions": [session(1, "interrupted", None, 1100.0, 200.0)]}))

    c = root / "results" / "p" / "runs" / "p-c"
    c.mkdir(parents=True)
    (c / "scene.yaml").write_text(yaml.safe_dump(dict(SMALL, name="p-c")))
    limit_c = job_resources(Scene.from_file(c / "scene.yaml"), 1, 30)["simulate"]["runtime"]
    assert limit_c != 1
    comp = root / "cluster" / "jobcomp.txt"
    comp.write_text(comp.read_text().replace("{limit_c}", str(limit_c)))
    (c / "meta.json").write_text(json.dumps({
        "status": "ok", "derived": {}, "sessions": [dict(session(1, "done", None, 400.0, 80.0),
                                                         started="2026-12-21T14:45:38+0000")]}))

    rec = job_record.record(root)
    jobs = {j["job_id"]: j for j in rec["jobs"]}
    assert [j["job_id"] for j in rec["jobs"]] == ["1", "2", "3", "4", "5", "6"]      # numeric order
    assert jobs["5"]["run"] == "p-c" and jobs["5"]["rule"].startswith("simulate")
    assert jobs["6"]["run"] == "" and jobs["6"]["rule"] == ""
    assert {r["run"]: r for r in rec["runs"]}["p-c"]["simulate_jobs"] == 1
    assert jobs["1"]["state"] == "FAILED" and jobs["1"]["time_limit_minutes"] == 19
    assert jobs["1"]["elapsed_seconds"] == 17 * 60 + 17 and jobs["1"]["exit_code"] == "1:0"
    assert (jobs["4"]["rule"], jobs["4"]["run"], jobs["4"]["sweep"]) == ("analyse", "p-a", "p")
    runs = {r["run"]: r for r in rec["runs"]}
    ra, rb = runs["p-a"], runs["p-b"]
    assert ra["status"] == "ok" and ra["analysed"] and rb["status"] == "interrupted" and not rb["analysed"]
    # two simulate jobs carried p-a (the analysis job is not one of them); one resume, at 387343
    assert ra["simulate_jobs"] == 2 and ra["simulate_job_states"] == ["FAILED", "COMPLETED"]
    assert ra["simulate_jobs_elapsed_seconds"] == (17 * 60 + 17) + 9 * 60
    assert ra["sessions"] == 2 and ra["outcomes"] == ["interrupted", "done"]
    assert ra["resumed_from_steps"] == [387343] == ra["restarts"]
    assert ra["wall_seconds"] == 1508.5 and ra["cpu_seconds"] == 265.5
    assert rb["simulate_jobs"] == 1 and rb["sessions"] == 1 and rb["steps"] == 2251561

    out = tmp_path / "doc" / "jobs.json"
    job_record.write(rec, out)
    assert json.loads(out.read_text())["runs"] == json.loads(json.dumps(rec["runs"]))
    lines = out.with_suffix(".csv").read_text().splitlines()
    assert lines[0] == ",".join(job_record.JOB_FIELDS) and len(lines) == 7
    assert not list(out.parent.glob("*.tmp"))
