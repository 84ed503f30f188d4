#!/usr/bin/env python3
"""What each SLURM job of the validation sweeps did, and what each run folder says about it.

    python scripts/job_record.py [--root /root/shearcell-paper] [-o docs/validation/jobs.json]

Sources (nothing is estimated):
- SLURM: ``cluster/jobcomp.txt`` (jobcomp/filetxt: one line per finished job with its state, time
  limit in minutes, start and end) and ``squeue`` for the jobs still queued or running;
- Snakemake's job logs ``.snakemake/slurm_logs/rule_<rule>/<run>/<jobid>.log``: which rule and run a
  job was (the job's name is the workflow's id, the same for every job);
- each run folder's ``meta.json`` (``incomplete/meta.json`` while it runs): its sessions (one per
  job that ran the engine: wall-time limit it was given, outcome, step it resumed from, CPU and wall
  seconds) and restarts.

Writes the JSON (``jobs`` and ``runs``) and a CSV of the jobs beside it, each atomically.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import time
from datetime import datetime, timezone
from pathlib import Path

DEFAULT_ROOT = Path("/root/shearcell-paper")
JOB_FIELDS = ("job_id", "rule", "run", "sweep", "state", "time_limit_minutes", "start", "end",
              "elapsed_seconds", "exit_code")


def _kv(line: str) -> dict:
    return dict(re.findall(r"(\w+)=(\S*)", line))


def _seconds(a: str, b: str) -> float | None:
    try:
        return (datetime.fromisoformat(b) - datetime.fromisoformat(a)).total_seconds()
    except ValueError:
        return None


def job_logs(root: Path) -> dict[str, dict]:
    """job id -> {rule, run, log} from Snakemake's SLURM job logs."""
    out = {}
    for log in (root / ".snakemake" / "slurm_logs").glob("rule_*/*/*.log"):
        out[log.stem] = {"rule": log.parent.parent.name.removeprefix("rule_"), "run": log.parent.name,
                         "log": str(log.relative_to(root))}
    return out


def finished_jobs(root: Path) -> list[dict]:
    path = root / "cluster" / "jobcomp.txt"
    if not path.exists():
        return []
    jobs = []
    for line in path.read_text().splitlines():
        kv = _kv(line)
        if "JobId" not in kv:
            continue
        jobs.append({"job_id": kv["JobId"], "state": kv.get("JobState", ""),
                     "time_limit_minutes": _num(kv.get("TimeLimit")), "start": kv.get("StartTime", ""),
                     "end": kv.get("EndTime", ""), "elapsed_seconds": _seconds(kv.get("StartTime", ""),
                                                                               kv.get("EndTime", "")),
                     "exit_code": kv.get("ExitCode", "")})
    return jobs


def _num(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return v


def live_jobs(root: Path) -> list[dict]:
    env = dict(os.environ, SLURM_CONF=str(root / "cluster" / "slurm.conf"))
    try:
        r = subprocess.run(["squeue", "-h", "-o", "%i|%T|%l|%S|%M"], capture_output=True, text=True, env=env,
                           timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return []
    if r.returncode != 0:
        return []
    jobs = []
    for line in r.stdout.splitlines():
        jid, state, limit, start, elapsed = line.split("|")
        jobs.append({"job_id": jid, "state": state, "time_limit_minutes": _limit_minutes(limit),
                     "start": start if start != "N/A" else "", "end": "", "elapsed_seconds": _clock(elapsed),
                     "exit_code": ""})
    return jobs


def _clock(text: str) -> float | None:
    """[days-][hours:]minutes:seconds in seconds."""
    m = re.fullmatch(r"(?:(\d+)-)?(?:(\d+):)?(\d+):(\d+)", text.strip())
    if not m:
        return None
    d, h, mi, s = (int(g or 0) for g in m.groups())
    return float(((d * 24 + h) * 60 + mi) * 60 + s)


def _limit_minutes(text: str):
    s = _clock(text)
    return s / 60.0 if s is not None else text


def _simulate_limit(run_dir: Path, sessions: list[dict], max_runtime: int) -> float | None:
    """The time limit (minutes) the workflow gives this run's simulate jobs (shearcell.plan.job_resources)."""
    from shearcell.analysis.errors import ShearcellError
    from shearcell.plan import job_resources
    from shearcell.scene import Scene
    try:
        scene = Scene.from_file(run_dir / "scene.yaml")
    except (ShearcellError, OSError, ValueError):     # no scene, or one this version refuses: no limit
        return None
    ranks = max([s.get("mpi_ranks") or 1 for s in sessions] or [1])
    return float(job_resources(scene, ranks, max_runtime)["simulate"]["runtime"])


def run_records(root: Path, max_runtime: int = 30) -> list[dict]:
    out = []
    for meta_path in sorted(root.glob("results/*/runs/*/meta.json")) + sorted(
            root.glob("results/*/runs/*/incomplete/meta.json")):
        complete = meta_path.parent.name != "incomplete"
        run_dir = meta_path.parent if complete else meta_path.parent.parent
        if not complete and (run_dir / "meta.json").exists():
            continue
        meta = json.loads(meta_path.read_text())
        sessions = meta.get("sessions") or []
        out.append({
            "run": run_dir.name, "sweep": run_dir.parent.parent.name,
            "status": meta.get("status", ""), "analysed": (run_dir / "summary.json").exists(),
            "sessions": len(sessions),
            "outcomes": [s.get("outcome", "running") for s in sessions],
            "walltime_limits_seconds": [s.get("walltime_seconds") for s in sessions],
            "resumed_from_steps": [s.get("resumed_from_step") for s in sessions if s.get("resumed_from_step")],
            "launchers": sorted({s.get("launcher", "") for s in sessions}),
            "mpi_ranks": sorted({s.get("mpi_ranks") for s in sessions if s.get("mpi_ranks") is not None}),
            "wall_seconds": sum(s.get("wall_seconds", 0.0) for s in sessions),
            "cpu_seconds": sum(s.get("cpu_seconds", 0.0) for s in sessions),
            "restarts": meta.get("restarts", []),
            "steps": (meta.get("derived") or {}).get("step_end"),
            "session_starts": [s.get("started") for s in sessions],
            "simulate_limit_minutes": _simulate_limit(run_dir, sessions, max_runtime),
        })
    return out


def engine_niceness(root: Path) -> list[dict]:
    """Niceness of every engine process running in a run folder under ``root`` (slurmd's, inherited)."""
    out = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cwd = Path(os.readlink(proc / "cwd"))
            cmd = (proc / "cmdline").read_bytes().split(b"\0")[0].decode(errors="replace")
            stat = (proc / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if Path(cmd).name in ("lmp", "liggghts", "lmp_serial", "lmp_mpi") and root in cwd.parents:
            out.append({"pid": int(proc.name), "run_folder": str(cwd.relative_to(root)), "nice": int(stat[16])})
    return sorted(out, key=lambda r: r["run_folder"])


def _utc_naive(text: str):
    """A session's start ('2026-12-21T13:37:03+0000') or SLURM's time (local, here UTC) as naive UTC."""
    try:
        t = datetime.fromisoformat(text.replace("+0000", "+00:00"))
    except (ValueError, AttributeError):
        return None
    return t.astimezone(timezone.utc).replace(tzinfo=None) if t.tzinfo else t


def sessions_by_job(jobs: list[dict], runs: list[dict]) -> dict[str, str]:
    """job id -> run, for jobs whose Snakemake log is gone (the plugin deletes a successful job's
    log unless told not to): the one run that started an engine session during the job and whose
    simulate jobs get the job's time limit (an analysis job, whose limit differs, starts none)."""
    out = {}
    for j in jobs:
        a, b = _utc_naive(j.get("start")), _utc_naive(j.get("end")) or datetime.utcnow()
        if a is None:
            continue
        hits = {r["run"] for r in runs for t in r["session_starts"]
                if t and a <= _utc_naive(t) <= b and r.get("simulate_limit_minutes") == j.get("time_limit_minutes")}
        if len(hits) == 1:
            out[j["job_id"]] = hits.pop()
    return out


def record(root: Path, max_runtime: int = 30) -> dict:
    logs = job_logs(root)
    seen = {}
    for j in finished_jobs(root) + live_jobs(root):
        seen[j["job_id"]] = j                         # squeue's view replaces nothing finished
    jobs = []
    for jid in sorted(seen, key=lambda k: int(k) if k.isdigit() else k):
        j = dict(seen[jid])
        info = logs.get(jid, {})
        j["rule"], j["run"] = info.get("rule", ""), info.get("run", "")
        j["sweep"] = ""
        jobs.append(j)
    runs = run_records(root, max_runtime)
    by_session = sessions_by_job([j for j in jobs if not j["rule"]], runs)
    for j in jobs:
        if not j["rule"] and j["job_id"] in by_session:
            j["rule"], j["run"] = "simulate (from the run's sessions; log deleted)", by_session[j["job_id"]]
    sweep_of = {r["run"]: r["sweep"] for r in runs}
    for j in jobs:
        j["sweep"] = sweep_of.get(j["run"], "")
    for r in runs:
        mine = [j for j in jobs if j["run"] == r["run"] and j["rule"].startswith("simulate")]
        r["simulate_jobs"] = len(mine)
        r["simulate_job_states"] = [j["state"] for j in mine]
        r["simulate_jobs_elapsed_seconds"] = sum(j["elapsed_seconds"] or 0.0 for j in mine)
    return {"generated": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
            "command": "python scripts/job_record.py --root " + str(root),
            "root": str(root), "engines_running": engine_niceness(root), "jobs": jobs, "runs": runs}


def write(rec: dict, out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(rec, indent=1) + "\n")
    tmp.replace(out)
    c = out.with_suffix(".csv")
    tmp = c.with_name(c.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=JOB_FIELDS)
        w.writeheader()
        for j in rec["jobs"]:
            w.writerow({k: j.get(k, "") for k in JOB_FIELDS})
    tmp.replace(c)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=DEFAULT_ROOT)
    ap.add_argument("-o", "--out", type=Path, default=Path("docs/validation/jobs.json"))
    ap.add_argument("--max-runtime", type=int, default=30,
                    help="the workflow's max_runtime in minutes (scripts/paper_cluster.py: 30)")
    a = ap.parse_args(argv)
    if not a.root.is_dir():
        raise SystemExit(f"{a.root}: no such folder (the cluster's root, see scripts/paper_cluster.py)")
    rec = record(a.root.resolve(), a.max_runtime)
    write(rec, a.out)
    print(f"{a.out}: {len(rec['jobs'])} jobs, {len(rec['runs'])} runs")


if __name__ == "__main__":
    main()
