"""``uvcosim reproduce --table3`` (issue 27 item 5): the one-seed Table 3 through the real CLI, a shortened run by
default and the paper's 200 s and a two-pair run behind the opt-in ``campaign`` marker; never part of reproduce's default run."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from uvcosim.study import table3
from uvcosim.study.reproduce import build_parser
from uvcosim.study.sensing import NAMES


def _reproduce(out, stop, *extra):
    return subprocess.run([sys.executable, "-m", "uvcosim.cosim.cli.main", "reproduce", "--stop-time", str(stop),
                           "--cases", "with_noise/proposed", "--table3", "--jobs", "2", "--out", str(out), *extra],
                          capture_output=True, text=True, timeout=3600)


def _check(out, stop, pairs=1):
    doc = json.loads((out / "table3" / "metrics.json").read_text())
    assert list(doc["cases"]) == list(NAMES)
    for case in NAMES:
        assert list(doc["cases"][case]) == list(table3.CONTROLLERS)
        for ctrl, cell in doc["cases"][case].items():
            assert len(cell["runs"]) == pairs and all("error" not in r for r in cell["runs"]), (case, ctrl, cell)
    assert doc["cases"]["ideal"]["variant"]["system_file"] == "study/systems/noise_aware_ekf-fmu.toml"
    text = (out / "table3" / "table3.md").read_text()
    assert len([line for line in text.splitlines() if line.startswith("| ") and "Strategy" not in line]) == 20
    assert f"Tf = {stop:g} s" in text
    assert (out / "table3" / "table3_worst.png").stat().st_size > 10_000
    return doc


def test_table3_is_an_option_not_the_default():
    assert build_parser().parse_args([]).table3 is False


def test_a_cell_counts_the_runs_that_kept_the_band_with_the_wilson_interval():
    runs = [{"region_reachable_true": True, "worst_ratio_true": 0.8, "returncode": 0}] * 19 + \
           [{"region_reachable_true": False, "worst_ratio_true": 1.2, "returncode": 0}]
    cell = table3._cell(runs)
    assert (cell["kept"], cell["judged"], cell["worst_median"], cell["worst_min_max"]) == (19, 20, 0.8, [0.8, 1.2])
    assert cell["wilson95"] == pytest.approx([0.7639, 0.9911], abs=1e-4)  # Wilson 1927 at 19 of 20


def test_reproduce_table3_short(tmp_path):
    proc = _reproduce(tmp_path / "r", 0.2)
    assert proc.returncode == 0, proc.stderr[-3000:]
    doc = _check(tmp_path / "r", 0.2)
    # the overrides are the campaign's: the variant's EKF is told each case's noise levels, the others are not
    sets = table3.conditions()
    assert "observer.noise_rms" in sets["navigation"]["variant"] and "observer.noise_rms" not in sets["navigation"]["proposed"]
    assert sets["navigation-dropout"]["proposed"]["plant.dropout_start"] == "100.0"
    assert doc["settings"]["seed_pairs"] == [[2, 1]]  # reproduce's default seeds (noise 2, current 1)


@pytest.mark.campaign
def test_reproduce_table3_with_seed_pairs_adds_the_band_kept_share(tmp_path):
    seeds = tmp_path / "pairs.txt"
    seeds.write_text("# noise current\n1001 2001\n1002 2002\n")
    proc = _reproduce(tmp_path / "r", 0.2, "--table3-seeds", str(seeds), "--no-figures")
    assert proc.returncode == 0, proc.stderr[-3000:]
    doc = json.loads((tmp_path / "r" / "table3" / "metrics.json").read_text())
    cell = doc["cases"]["paper"]["variant"]
    assert len(cell["runs"]) == 2 and cell["summary"]["judged"] == 2
    assert "band kept" in (tmp_path / "r" / "table3" / "table3.md").read_text()
    bad = _reproduce(tmp_path / "x", 0.2, "--table3-seeds", str(tmp_path / "missing.txt"))
    assert bad.returncode == 2 and "--table3-seeds" in bad.stderr


@pytest.mark.campaign
def test_reproduce_table3_over_the_papers_200_s(tmp_path):
    proc = _reproduce(tmp_path / "r", 200.0)
    assert proc.returncode == 0, proc.stderr[-3000:]
    doc = _check(tmp_path / "r", 200.0)
    variant = doc["cases"]["ideal"]["variant"]["runs"][0]
    assert variant["region_reachable_true"] is True and variant["returncode"] == 0
