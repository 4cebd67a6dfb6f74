"""The registry (uvcosim.cosim.system.registry): builtin: FMUs, shipped systems and sub-commands that the plant
and the study declare as entry points, found by the master without importing them."""
from __future__ import annotations

import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

from uvcosim.cosim.system import registry
from uvcosim.cosim.cli.run import inspect_main, run_main

import uvcosim.study

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = Path(uvcosim.study.__file__).resolve().parent / "systems"  # the study package in use: checkout or installed


def uvcosim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "uvcosim.cosim.cli.main", *args], capture_output=True, text=True, cwd=cwd, check=False,
                          timeout=120)


def test_the_packages_register_the_builtin_fmus_systems_and_commands():
    assert registry.names(registry.FMUS) == ['BacksteppingController', 'BacksteppingController_fmi3', 'ConventionalRegionController', 'ConventionalRegionController_fmi3', 'HighGainObserver', 'HighGainObserver_fmi3', 'NavigationEKF', 'NavigationEKF_fmi3', 'NoiseAwareRegionController', 'NoiseAwareRegionController_fmi3', 'NussbaumObserver', 'NussbaumObserver_fmi3', 'ProposedDigitalController', 'ProposedDigitalController_fmi3', 'ReferenceTrajectory', 'ReferenceTrajectory_fmi3', 'RegionTrackingController', 'RegionTrackingController_fmi3', 'RexROV', 'RexROV_fmi3']  # noqa: E501
    assert registry.names(registry.SYSTEMS) == ["backstepping", "backstepping-fmu", "conventional", "conventional-fmu",
                                                "noise_aware_ekf", "noise_aware_ekf-fmu", "proposed", "proposed-digital-fmu", "proposed-fmu"]
    assert registry.names(registry.COMMANDS) == ["build-fmu", "campaign", "reproduce"]
    assert registry.names(registry.CAMPAIGNS) == ["latency", "mismatch", "table2", "table3"]
    assert registry.campaign_path("builtin:table2").name == "table2.toml"


@pytest.mark.parametrize("group", [registry.FMUS, registry.SYSTEMS, registry.COMMANDS])
def test_the_installed_entry_points_are_the_ones_pyproject_declares(group):
    """A stale install (pyproject changed, not re-installed) would resolve other names."""
    import tomllib
    installed = {e.name: e.value for e in metadata.entry_points(group=group)}
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"].get(group, {})
    assert declared and installed == declared


def test_shipped_systems_resolve_to_the_study_files():
    for name in ("proposed", "backstepping", "conventional"):
        assert Path(registry.system_path(f"builtin:{name}")) == SHIPPED / f"{name}.toml"
    assert registry.system_path("some/file.toml") == "some/file.toml"


def test_builtin_fmu_is_the_plant_builders_fmu():
    from uvcosim.fmu_plant.build import ensure_fmu
    assert registry.fmu_path("builtin:RexROV") == ensure_fmu(fmi_version=2)


@pytest.mark.parametrize("call, message", [
    (lambda: registry.fmu_path("builtin:BlueROV"),
     "unknown built-in FMU 'builtin:BlueROV' (known: " + ", ".join("builtin:" + n for n in ['BacksteppingController', 'BacksteppingController_fmi3', 'ConventionalRegionController', 'ConventionalRegionController_fmi3', 'HighGainObserver', 'HighGainObserver_fmi3', 'NavigationEKF', 'NavigationEKF_fmi3', 'NoiseAwareRegionController', 'NoiseAwareRegionController_fmi3', 'NussbaumObserver', 'NussbaumObserver_fmi3', 'ProposedDigitalController', 'ProposedDigitalController_fmi3', 'ReferenceTrajectory', 'ReferenceTrajectory_fmi3', 'RegionTrackingController', 'RegionTrackingController_fmi3', 'RexROV', 'RexROV_fmi3']) + ")"),  # noqa: E501
    (lambda: registry.system_path("builtin:nope"),
     "unknown shipped system 'builtin:nope' (known: builtin:backstepping, builtin:backstepping-fmu, "
     "builtin:conventional, builtin:conventional-fmu, builtin:noise_aware_ekf, builtin:noise_aware_ekf-fmu, "
     "builtin:proposed, builtin:proposed-digital-fmu, builtin:proposed-fmu)"),
])
def test_unknown_builtin_names_list_the_known_ones(call, message):
    with pytest.raises(registry.RegistryError) as info:
        call()
    assert str(info.value) == message


def test_a_broken_provider_is_named_with_its_reason(tmp_path, monkeypatch):
    (tmp_path / "fake_provider.py").write_text(
        "def failing():\n    raise RuntimeError('no compiler')\n\nnot_a_path = lambda: 42\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    entries = {"missing": metadata.EntryPoint("missing", "no_such_module_xyz:f", registry.FMUS),
               "failing": metadata.EntryPoint("failing", "fake_provider:failing", registry.FMUS),
               "number": metadata.EntryPoint("number", "fake_provider:not_a_path", registry.FMUS)}
    monkeypatch.setattr(registry, "_entries", lambda group: entries)
    with pytest.raises(registry.RegistryError, match=r"built-in FMU 'missing': cannot load its provider "
                                                     r"no_such_module_xyz:f \(ModuleNotFoundError"):
        registry.fmu_path("builtin:missing")
    with pytest.raises(registry.RegistryError, match=r"^builtin:failing: no compiler$"):
        registry.fmu_path("builtin:failing")
    with pytest.raises(registry.RegistryError, match=r"^builtin:number: its provider gave 42, not a path$"):
        registry.fmu_path("builtin:number")


def test_run_builtin_system_is_the_shipped_file(tmp_path, monkeypatch):
    by_path = tmp_path / "by_path"
    assert run_main([str(SHIPPED / "proposed.toml"), "--stop-time", "0.02", "-o", str(by_path), "--no-progress"]) == 0
    monkeypatch.chdir(tmp_path)  # default output directory: results/<system file stem>
    assert run_main(["builtin:proposed", "--stop-time", "0.02", "--no-progress"]) == 0
    by_name = tmp_path / "results" / "proposed"
    for name in ("fast.csv", "slow.csv"):
        assert (by_name / name).read_bytes() == (by_path / name).read_bytes()


def test_run_unknown_builtin_system_is_a_config_error(capsys):
    assert run_main(["builtin:nope", "--no-progress"]) == 64
    err = capsys.readouterr().err
    assert "unknown shipped system 'builtin:nope'" in err and "builtin:proposed" in err


def test_inspect_builtin_system(capsys):
    assert inspect_main(["builtin:proposed"]) == 0
    out = capsys.readouterr().out
    assert f"system {SHIPPED / 'proposed.toml'}:" in out
    assert "evaluation order:" in out and "slave controller (uvcosim.controllers.region_controller:" in out


def test_help_lists_the_registered_commands_and_unknown_ones_are_usage_errors():
    help_ = uvcosim("--help")
    assert help_.returncode == 0
    for name in ("run", "inspect", "export", "build-fmu", "campaign", "reproduce"):
        assert f"\n  {name} " in help_.stdout
    unknown = uvcosim("nope")
    assert unknown.returncode == 2
    assert "unknown command 'nope' (choose from run, inspect, export, dcp-slave, build-fmu, campaign, reproduce)" in unknown.stderr


def test_help_imports_no_provider():
    code = ("import sys; from uvcosim.cosim.cli import main as cli; cli._help(); "
            "print(sorted(m for m in sys.modules if '.'.join(m.split('.')[:2]) in ('uvcosim.study', 'uvcosim.fmu_plant', 'uvcosim.controllers')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60, check=False)
    assert out.returncode == 0, out.stderr
    # only the light entry-point modules that carry the help lines
    assert out.stdout.split("\n")[0] == "['uvcosim.fmu_plant', 'uvcosim.fmu_plant.entry_points', 'uvcosim.study', 'uvcosim.study.entry_points']"


def test_registered_commands_run_through_the_registry():
    proc = uvcosim("reproduce", "--help")
    assert proc.returncode == 0 and "--no-figures" in proc.stdout
    proc = uvcosim("build-fmu", "--help")
    assert proc.returncode == 0 and "--fmi-version" in proc.stdout
    proc = uvcosim("reproduce", "--cases", "nope")
    assert proc.returncode == 2 and "unknown case 'nope'" in proc.stderr
