"""The error-against-run-time curve ends on the summary's error; a contacts-only stress is mu_c
(and mu_c is reported beside mu when the kinetic stress is known)."""
import subprocess
import sys

import numpy as np
import pytest

from shearcell.analysis.driver import analyse, analyse_rundir
from shearcell.deck import render
from shearcell.run import run_deck
from shearcell.scene import Scene

from conftest import scene_dict


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """2D, 200 disks at I = 0.1, 101 contact frames over a strain of 1."""
    out = tmp_path_factory.mktemp("numbers")
    s = Scene.from_dict(scene_dict(
        strain={"compression": 10, "preparation": 0.3, "transient": 0.0, "sampling": 1.0},
        output={"timeseries_every": 0.01, "grains_every": 0.01, "contacts_every": 0.01},
        observables=["rheology", "decomposition", "accelerations", "correlations"],
        correlation={"l_max": 3.0, "dl": 0.1, "sectors": 0}))
    run_deck(render(s), s, out)
    return out


def test_error_against_run_time_ends_on_the_reported_error(run):
    res = analyse_rundir(run)
    obs, ev = res.summary["observables"], res.curves["error_vs_strain"]
    names = [k for k in ("mu", "P_yy", "phi", "Z", "C", "beta", "f", "A", "xi") if k + "_se" in ev]
    assert {"mu", "P_yy", "phi", "Z", "C", "f"} <= set(names)
    n = res.summary["frames"]["read"]
    assert ev["frames"][-1] == n
    strain = ev["sampled_strain"]
    for k in names:
        # the last point is the summary's value and error, to round-off (the same frames and blocks)
        assert ev[k + "_se"][-1] == pytest.approx(obs[k]["se"], rel=1e-12, abs=0), k
        assert ev[k][-1] == pytest.approx(obs[k]["value"], rel=1e-12, abs=0), k
        assert ev[k + "_n_blocks"][-1] == obs[k]["n_blocks"], k
        finite = np.isfinite(ev[k + "_se"]) & (ev[k + "_se"] > 0)
        assert finite.sum() >= 8, (k, ev[k + "_se"])
        assert strain[finite].max() / strain[finite].min() >= 8, (k, strain[finite])
        # short prefixes are cut into PREFIX_MIN_BLOCKS blocks and flagged; the long ones are not
        assert ev[k + "_lower_bound"][-1] == 0 and np.all(ev[k + "_n_blocks"] >= 4)


def test_a_contacts_only_stress_is_mu_c_never_mu(run, tmp_path):
    full = analyse(run / "grains.bin", run / "contacts.txt")
    only = analyse(None, run / "contacts.txt")
    o = only.summary["observables"]
    assert "mu" not in o and "P" not in o and "P_yy" not in o and "mu" not in only.table
    assert "kinetic part is missing" in only.summary["stress"] and "mu" in only.summary["not_computed"]
    # mu_c from the contact stress alone, by hand from the full analysis's contact stress columns
    t = full.table
    tau_c = 0.5 * (t["sigc_xy"] + t["sigc_yx"])
    P_c = -0.5 * (t["sigc_xx"] + t["sigc_yy"])
    assert o["mu_c"]["value"] == pytest.approx(tau_c.mean() / P_c.mean(), rel=1e-12)
    assert o["mu_c"]["value"] != pytest.approx(full.summary["observables"]["mu"]["value"], rel=1e-6)
    # with the kinetic stress known, mu_c is reported beside mu (the paper's mu: its stress is the
    # contacts'): the same contact stress ratio as the contacts-only analysis's, to round-off
    assert "kinetic" in full.summary["stress"]
    assert full.summary["observables"]["mu_c"]["value"] == pytest.approx(o["mu_c"]["value"], rel=1e-12)
    r = subprocess.run([sys.executable, "-m", "shearcell.cli", "analyse", "--contacts", str(run / "contacts.txt"),
                        "-o", str(tmp_path / "c")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert any(ln.strip().startswith("mu_c  =") for ln in lines) and not any(ln.strip().startswith("mu    =") for ln in lines)
    assert "kinetic part is missing" in r.stdout
