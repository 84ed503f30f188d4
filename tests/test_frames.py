"""The one frame loop (analysis/frames.py): pairing whatever the order, reading again when the
order defeats the memory-saving pairing, frames without a partner, and reductions that see each
kept frame once; the collision windows stream through it in time order."""
from __future__ import annotations

import numpy as np
import pytest

from dumpwriter import frame_text
from shearcell.analysis.collisions import analyse_windows
from shearcell.analysis.errors import AnalysisError
from shearcell.analysis.frames import FrameLoop
from shearcell.analysis.readers import DumpReader

N = 4


def grain_columns(step: int) -> dict:
    rng = np.random.default_rng(step)
    x = np.array([1.0, 3.0, 5.0, 7.0])
    return {"id": np.arange(1, N + 1), "x": x, "y": np.full(N, 5.0) + 0.01 * rng.random(N),
            "vx": rng.normal(size=N), "vy": rng.normal(size=N), "radius": np.full(N, 0.5), "mass": np.full(N, 0.785)}


def contact_columns(step: int) -> dict:
    # one touching pair (1, 2) at a step-dependent force; branch from 1 to 2
    f = 1.0 + step / 1000
    return {"id1": [1], "id2": [2], "dx": [-0.99], "dy": [0.0], "fnx": [-f], "fny": [0.0], "ftx": [0.0], "fty": [0.0]}


def write(path, steps, columns, kind):
    path.write_text("".join(frame_text(s, columns(s), kind=kind) for s in steps))
    return path


class Recorder:
    """A reduction that counts what it is given."""

    def prepare(self):
        self.prepared = getattr(self, "prepared", 0) + 1
        self.seen = []

    def frame(self, fr):
        assert fr.grains is fr.grains           # converted once, however often asked
        self.seen.append((fr.step, fr.interactions.n))

    def conclude(self, steps):
        self.kept = [s for s in steps]


def readers(tmp_path, grain_steps, contact_steps):
    g = DumpReader(write(tmp_path / "g.txt", grain_steps, grain_columns, "atoms"), "atoms", ("id", "x", "y"))
    c = DumpReader(write(tmp_path / "c.txt", contact_steps, contact_columns, "entries"), "entries",
                   ("id1", "id2", "fnx", "fny", "ftx", "fty"))
    return g, c


def test_frames_in_an_order_the_pairing_cannot_follow_are_read_again_from_the_start(tmp_path):
    # contacts start at the last step: the first grain frame's partner is released, then the
    # contacts go back to it, so the loop reads everything again keeping every frame
    loop = FrameLoop(*readers(tmp_path, [0, 100, 200, 300], [300, 0, 100, 200]), name="t")
    rec = Recorder()
    report = loop.run([rec])
    loop.conclude([rec], sorted(report.steps))
    assert rec.prepared == 2
    assert sorted(s for s, _ in rec.seen) == [0, 100, 200, 300]
    assert all(n == 1 for _, n in rec.seen)
    assert rec.kept == [0, 100, 200, 300]
    assert report.unmatched == {"grains": 0, "contacts": 0}
    # the same frames as an in-order pair of files
    (tmp_path / "o").mkdir()
    ordered = FrameLoop(*readers(tmp_path / "o", [0, 100, 200, 300], [0, 100, 200, 300]), name="t")
    rec2 = Recorder()
    ordered.conclude([rec2], sorted(ordered.run([rec2]).steps))
    assert rec2.prepared == 1 and sorted(rec2.seen) == sorted(rec.seen)


def test_a_frame_without_a_partner_is_refused_unless_allowed_and_counted_either_way(tmp_path):
    g, c = readers(tmp_path, [0, 100, 200], [0, 200])
    with pytest.raises(AnalysisError, match=r"1 grain frame\(s\) of .*g.txt have no contact frame of the same "
                                            r"timestep in .*c.txt \(timesteps 100\)"):
        FrameLoop(g, c, name="t").run([Recorder()])
    g, c = readers(tmp_path, [0, 100, 200], [0, 200])
    rec = Recorder()
    report = FrameLoop(g, c, name="t", allow_unmatched=True).run([rec])
    assert report.unmatched == {"grains": 1, "contacts": 0} and [s for s, _ in rec.seen] == [0, 200]
    # outside the window a lone frame does not count against the run
    g, c = readers(tmp_path, [0, 100, 200], [0, 200])
    report = FrameLoop(g, c, name="t", in_window=lambda s: s != 100).run([Recorder()])
    assert report.steps == [0, 200]


def test_collision_windows_stream_in_time_order_and_refuse_a_frame_out_of_order(tmp_path):
    steps = [0, 1, 2, 3, 10, 11, 12]
    write(tmp_path / "g.txt", steps, grain_columns, "atoms")
    write(tmp_path / "c.txt", steps, contact_columns, "entries")
    out = analyse_windows(tmp_path / "g.txt", tmp_path / "c.txt", e_of_pair=lambda m: np.full(np.shape(m), 0.5),
                          dt_step=1e-3, gamma_dot=0.1, dimension=2)
    assert out["facts"]["frames"] == len(steps)
    back = [0, 1, 3, 2, 10, 11, 12]
    write(tmp_path / "g2.txt", back, grain_columns, "atoms")
    write(tmp_path / "c2.txt", back, contact_columns, "entries")
    with pytest.raises(AnalysisError, match="timestep 2 comes after timestep 3: collision windows are read in time order"):
        analyse_windows(tmp_path / "g2.txt", tmp_path / "c2.txt", e_of_pair=lambda m: np.full(np.shape(m), 0.5),
                        dt_step=1e-3, gamma_dot=0.1, dimension=2)
