"""Run every benchmark in sequence (each records bench/results/<name>.json)."""
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
for script, args in [("bench_readers.py", []), ("bench_correlations.py", []), ("bench_control.py", []),
                     ("bench_analysis_cost.py", []), ("bench_analysis_cost.py", ["--no-correlations"]),
                     ("bench_plan.py", []), ("bench_cost_breakdown.py", ["--repeat", "2"]),
                     ("bench_control_scan.py", []), ("bench_barostat.py", []),
                     ("bench_control.py", ["--N", "1000", "--repeat", "2", "--name", "control_barostat_N1000"]),
                     ("bench_control.py", ["--N", "4000", "--repeat", "2", "--name", "control_barostat_N4000"]),
                     ("bench_control.py", ["--N", "1000", "--control", "nph", "--name", "control_nph_N1000"]),
                     ("bench_control.py", ["--N", "4000", "--control", "nph", "--name", "control_nph_N4000"]),
                     ("bench_insitu.py", []), ("bench_insitu_analysis.py", []),
                     ("bench_scale.py", []), ("bench_mpi.py", []),
                     ("bench_adaptive.py", ["--N", "200", "--I", "0.1", "0.2", "--seeds", "1", "2", "3", "--cap", "60"]),
                     ("bench_adaptive_checks.py", []), ("bench_calibrate.py", []),
                     ("bench_barostat_phi.py", []), ("docs_adaptive.py", [])]:
    print(f"== {script} {' '.join(args)}", flush=True)
    subprocess.run([sys.executable, str(HERE / script), *args], check=True)
