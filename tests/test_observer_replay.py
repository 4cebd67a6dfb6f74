"""study.observer_replay: a recorded run's observer, re-run offline on its recorded inputs."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cosim.run_cli import run_system_file
from study import observer_replay
from study.observer_replay import ReplayError

SYSTEM = Path(__file__).resolve().parents[1] / "study" / "systems" / "noise_aware.toml"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The shipped variant, 3 s with the paper's noise (the observer's x1_hat is recorded every 10th point)."""
    out = tmp_path_factory.mktemp("replay") / "run"
    result = run_system_file(SYSTEM, out, overrides=["plant.noise_enabled=true", "plant.seed_noise=5"], stop_time=3.0)
    assert result.status == "completed"
    return out


def test_the_replay_reproduces_the_run_and_a_parameter_changes_it(run):
    time, out, params = observer_replay.replay(run, inputs={"u": "controller.u"})
    assert len(time) == 3001 and params == {}
    result = observer_replay.compare(run, time, out, "x1_hat", "plant.eta", after=1.0)
    assert result["in_loop"]["file"] == "slow.csv"
    assert result["in_loop"]["replay_minus_loop_max"] < 1e-12  # the same observer on the same inputs
    np.testing.assert_allclose(result["max"], result["in_loop"]["max"], rtol=0.2)  # every point vs every 10th
    _, other, params = observer_replay.replay(run, overrides=["observer.accel_noise=[0.3, 0.3, 0.3, 0.3, 0.3, 0.3]",
                                                              "plant.seed_noise=9"], inputs={"u": "controller.u"})
    assert params == {"accel_noise": [0.3] * 6}  # only the replayed slave's overrides
    assert np.abs(other["x1_hat"][1500:, :3] - out["x1_hat"][1500:, :3]).max() > 1e-3


def test_what_cannot_be_replayed_is_named(run, tmp_path, capsys):
    with pytest.raises(ReplayError, match=r"thrust_to_observer\.u is not in fast\.csv.*--input u="):
        observer_replay.replay(run)
    with pytest.raises(ReplayError, match="no slave 'obsrver'"):
        observer_replay.replay(run, slave="obsrver")
    with pytest.raises(ReplayError, match="slave 'plant': .*not a Python slave"):
        observer_replay.replay(run, slave="plant")
    with pytest.raises(ReplayError, match="fix_period"):
        observer_replay.replay(run, overrides=["observer.fix_period=-1"], inputs={"u": "controller.u"}, stop=0.01)
    with pytest.raises(ReplayError, match="--set 'observer'"):
        observer_replay.replay(run, overrides=["observer"])
    only_slow = tmp_path / "slow_only"
    only_slow.mkdir()
    for name in ("slow.csv", "slow.csv.meta.json"):
        (only_slow / name).write_bytes((run / name).read_bytes())
    with pytest.raises(ReplayError, match="every 10th point"):
        observer_replay.replay(only_slow, inputs={"u": "controller.u"})
    meta = json.loads((run / "fast.csv.meta.json").read_text())
    meta["step"] = 0
    bad = tmp_path / "bad_step"
    bad.mkdir()
    (bad / "fast.csv").write_bytes((run / "fast.csv").read_bytes())
    (bad / "fast.csv.meta.json").write_text(json.dumps(meta))
    with pytest.raises(ReplayError, match="step = 0"):
        observer_replay.replay(bad, inputs={"u": "controller.u"})
    assert observer_replay.main([str(run)]) == 2
    assert "--input u=SLAVE.PORT" in capsys.readouterr().out
    assert observer_replay.main([str(run), "--input", "u=controller.u", "--after", "1", "--stop", "2"]) == 0
    out = capsys.readouterr().out
    assert "x1_hat - plant.eta after 1 s" in out and "replay minus run at its points: 0" in out


def test_a_crafted_metadata_file_imports_nothing_of_its_own(run, tmp_path):
    meta = json.loads((run / "fast.csv.meta.json").read_text())
    for target, text in (("replay_planted_module:Thing", "not part of an installed package"),
                         ("os:path", "not part of an installed package")):
        meta["slaves"]["observer"] = target
        crafted = tmp_path / target.split(":")[0]
        crafted.mkdir()
        (crafted / "fast.csv").write_bytes((run / "fast.csv").read_bytes())
        (crafted / "fast.csv.meta.json").write_text(json.dumps(meta))
        (tmp_path / "replay_planted_module.py").write_text("raise SystemExit('imported')\n")
        with pytest.raises(ReplayError, match=text):
            observer_replay.replay(crafted, inputs={"u": "controller.u"})
