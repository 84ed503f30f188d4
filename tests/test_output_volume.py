"""The predicted output volume of a scene (shearcell check, plan, the batch jobs' disk) against the
files a real run writes, and the refusal past the limit."""
import subprocess

import pytest
import yaml

from conftest import scene_dict
from shearcell.check import check_scene
from shearcell.deck import render
from shearcell.plan import job_resources, plan_scene
from shearcell.run import run_deck
from shearcell.scene import Scene
from shearcell.volume import MAX_OUTPUT_GB, output_volume


@pytest.mark.parametrize("D, N", [(2, 150), (3, 200)])
def test_prediction_against_a_real_run(tmp_path, D, N):
    """Frames exactly; the binary grain dump to its header's rounding; the time series within its
    row's spread; the contact dump at least the real one (pairs at the isostatic bound)."""
    s = Scene.from_dict(scene_dict(
        dimension=D, N=N, strain={"compression": 8, "preparation": 0.1, "transient": 0.0, "sampling": 0.2},
        output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.04},
        observables=["rheology", "decomposition", "accelerations"]))
    run_deck(render(s), s, tmp_path)
    v = output_volume(s)
    text = (tmp_path / "contacts.txt").read_text()
    assert v["contacts"]["frames"] == text.count("ITEM: TIMESTEP")
    from shearcell.analysis.readers import DumpReader
    assert v["grains"]["frames"] == len(list(DumpReader(tmp_path / "grains.bin")))
    rows = [x for x in (tmp_path / "timeseries.txt").read_text().splitlines() if not x.startswith("#")]
    assert v["timeseries"]["frames"] == len(rows)
    size = {k: (tmp_path / f).stat().st_size for k, f in
            (("grains", "grains.bin"), ("contacts", "contacts.txt"), ("timeseries", "timeseries.txt"))}
    assert size["grains"] <= v["grains"]["bytes"] <= 1.01 * size["grains"]
    assert v["timeseries"]["bytes"] == pytest.approx(size["timeseries"], rel=0.15)
    assert size["contacts"] <= v["contacts"]["bytes"]
    assert v["total_bytes"] == sum(v[k]["bytes"] for k in ("grains", "contacts", "timeseries"))


def big_scene(**output):
    """1e6 disks, a grain frame every 0.001 of 10 strains: ~560 GB of binary grain dumps (7 values a row)."""
    return scene_dict(N=10 ** 6, strain={"compression": 20, "preparation": 1, "transient": 1, "sampling": 10},
                      output={"grains_every": 0.001, "contacts_every": 0.05, **output},
                      observables=["rheology"])


def test_check_refuses_a_scene_past_the_limit_unless_raised(tmp_path):
    s = Scene.from_dict(big_scene(), "big.yaml")
    v = output_volume(s)
    assert abs(v["grains"]["frames"] / 10001 - 1) < 0.01 and v["grains"]["bytes"] > 500e9   # steps rounded per frame
    r = check_scene(s)
    why = [x for x in r.refusals if "would write about" in x]
    assert len(why) == 1 and why[0].startswith(f"big.yaml: the run would write about {v['total_bytes'] / 1e9:.3g} GB")
    assert f"more than the limit of {MAX_OUTPUT_GB:g} GB: raise 'output.grains_every'" in why[0]
    assert r.numbers["output_bytes"] == v["total_bytes"]
    # the scene's field, or the command line, raises the limit
    assert not [x for x in check_scene(Scene.from_dict(big_scene(max_gb=2000))).refusals if "would write" in x]
    assert not [x for x in check_scene(s, max_output_gb=2000).refusals if "would write" in x]
    (tmp_path / "big.yaml").write_text(yaml.safe_dump(big_scene()))
    out = subprocess.run(["shearcell", "check", str(tmp_path / "big.yaml")], capture_output=True, text=True)
    assert out.returncode == 1 and "would write about" in out.stdout and "Traceback" not in out.stderr
    assert "predicted output (limit)" in out.stdout
    out = subprocess.run(["shearcell", "check", str(tmp_path / "big.yaml"), "--max-output-gb", "2000"],
                         capture_output=True, text=True)
    assert "would write about" not in out.stdout


def test_plan_and_job_resources_carry_the_volume():
    s = Scene.from_dict(big_scene(max_gb=2000))
    v = output_volume(s)
    assert plan_scene(s).output_bytes == v["total_bytes"]
    assert job_resources(s)["simulate"]["disk_mb"] >= v["total_bytes"] / 1e6
