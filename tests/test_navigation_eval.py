"""uvcosim.study.navigation_eval on sweep folders written here (the layout of study.realistic's output)."""
from __future__ import annotations

import json

import pytest

from uvcosim.study import navigation_eval


def _sweep(folder, runs, exits):
    folder.mkdir(parents=True)
    (folder / "sweep.json").write_text(json.dumps({"runs": runs}))
    for name, t in exits.items():
        (folder / name).mkdir()
        text = "completed\n" if t is None else (
            f"warning: monitor: true error outside the band on axis x: |eta - x_d| = 0.31 >= b(t) = 0.3 at t = {t} s (first)\n"
            f"warning: monitor: true error outside the band at 5 of 200001 points (0 %): 0 in the start-up transient "
            f"(t < 1 s), 5 after (first after at t = {t} s)\n")
        (folder / name / "run.log").write_text(text)


def _run(kept, worst, energy):
    return {"returncode": 0, "region_reachable_true": kept, "worst_ratio_true": worst, "energy_N2s": energy}


def test_table_ratios_and_dropout_holds(tmp_path, capsys):
    nav = {"a": _run(True, 0.9, 2.0), "b": _run(False, 1.2, 3.0), "c": _run(True, 0.8, 2.0)}
    _sweep(tmp_path / "nav", nav, {"a": None, "b": 60.0, "c": None})
    drop = {"a": _run(False, 1.5, 2.2), "b": _run(False, 1.3, 3.1), "c": _run(True, 0.85, 2.1)}
    _sweep(tmp_path / "drop", drop, {"a": 106.5, "b": 60.0, "c": None})
    _sweep(tmp_path / "free", {n: _run(True, 0.5, 1.0) for n in "abc"}, {n: None for n in "abc"})
    assert navigation_eval.main(["--case", f"navigation={tmp_path / 'nav'}", "--case", f"navigation-dropout={tmp_path / 'drop'}",
                                 "--noise-free", str(tmp_path / "free")]) == 0
    out = capsys.readouterr().out
    assert "| `navigation` | 3 | 2 of 3 |" in out and "2.00 x" not in out and "2 x (2-3, 3 pairs)" in out
    d = json.loads(out[out.index("{"):])["dropout"]
    assert d["out_before"] == 1 and d["out_before_same_as_navigation"] == 1 and d["inside_at_start"] == 2
    assert d["left_during"] == 1 and d["hold_s"] == pytest.approx([6.5, 6.5, 6.5]) and d["never_left"] == 1
    assert d["navigation_kept"] == 2 and d["of_those_lost"] == 1
