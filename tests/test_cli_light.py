"""The command line starts light: `import mpc_mass.cli`, `--help`, `--version` and usage errors import neither CasADi
nor Pinocchio; the package's public names still import on first use (issue "A newcomer's first hour", item 5)."""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from mpc_mass.cli import main

ROOT = Path(__file__).resolve().parents[1]
HEAVY = "sorted(m for m in sys.modules if m.split('.')[0] in ('casadi', 'pinocchio'))"


def _python(code: str) -> subprocess.CompletedProcess:
    """Run `code` in a fresh interpreter with this checkout first on the path."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT,
                          timeout=120)


def test_importing_the_command_line_imports_neither_casadi_nor_pinocchio():
    done = _python(f"import mpc_mass.cli, sys; print({HEAVY})")
    assert done.returncode == 0, done.stderr
    assert done.stdout == "[]\n"


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["compare", "--help"], ["compare", "--duration", "-1"],
                                  ["compare", "--robot", "pandaa"], ["sweep", "--help"], ["clairvoyant", "--help"],
                                  ["view", "--help"], ["bench", "dynamics", "--robots", "kuka"]])
def test_help_version_and_usage_errors_stay_light(argv):
    """Each ends (SystemExit) before any heavy import: the parser, its checks and its messages are light."""
    code = (f"import sys\nfrom mpc_mass.cli import main\ntry:\n    main({argv!r})\nexcept SystemExit as exc:\n"
            f"    print('exit', exc.code)\nprint('heavy', {HEAVY})\n")
    done = _python(code)
    lines = done.stdout.splitlines()
    assert lines[-1] == "heavy []", done.stdout + done.stderr
    expected = 2 if argv[-1] in ("-1", "pandaa", "kuka") else 0
    assert lines[-2] == f"exit {expected}"


def test_version_is_the_installed_distributions(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out == f"mpc-mass {importlib.metadata.version('mpc_mass')}\n"


def test_version_falls_back_to_the_packages_own(monkeypatch, capsys):
    """A source tree that is not installed: `mpc_mass.__version__`, which is pyproject's version."""
    import mpc_mass

    def not_installed(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", not_installed)
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out == f"mpc-mass {mpc_mass.__version__}\n"
    if (ROOT / "pyproject.toml").is_file():  # a source checkout (CI also runs these tests against the wheel)
        project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
        assert mpc_mass.__version__ == project["version"]


@pytest.mark.parametrize("package", ["mpc_mass", "mpc_mass.sweep", "mpc_mass.viewer"])
def test_lazy_public_names_resolve_to_their_modules(package):
    """Every name of `__all__` imports on first use (and is the defining module's object); others are errors."""
    module = importlib.import_module(package)
    public = getattr(module, "_PUBLIC", None)
    if public is not None:
        assert sorted(module.__all__) == sorted(public)
    for name in module.__all__:
        value = getattr(module, name)
        home = importlib.import_module(public[name] if public else "mpc_mass.viewer.replay")
        assert value is getattr(home, name)
        assert name in dir(module)
    with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
        module.no_such_name  # noqa: B018


def test_from_mpc_mass_import_works_in_a_fresh_interpreter():
    done = _python("from mpc_mass import load_robot, reflected_mass, SymbolicRobot, DEFINITIONS\n"
                   "from mpc_mass import *\n"
                   "robot = load_robot('ur5')\n"
                   "print(type(robot).__name__, round(reflected_mass(robot, robot.q_home, [1.0, 0.0, 0.0]), 6) > 0,"
                   " SymbolicRobot.__name__, sorted(DEFINITIONS) == sorted(set(DEFINITIONS)), registry is not None)")
    assert done.returncode == 0, done.stderr
    assert done.stdout == "Robot True SymbolicRobot True True\n"


def test_the_light_defaults_agree_with_the_modules_they_mirror():
    """The command modules keep two constants of heavy modules instead of importing them."""
    import dataclasses

    from mpc_mass.bounds.clairvoyant import ClairvoyantSettings
    from mpc_mass.bounds.commands import KNOT_DT_S, PATH_BOUND
    from mpc_mass.bounds.path_dp import PathBoundSettings
    from mpc_mass.viewer import tracks
    from mpc_mass.viewer.commands import ANIMATE_FPS, LAYOUTS, MAX_SHOWN
    from mpc_mass.viewer.tracks import LAYOUTS as TRACK_LAYOUTS

    assert KNOT_DT_S == ClairvoyantSettings.knot_dt
    assert PATH_BOUND == dataclasses.asdict(PathBoundSettings())
    assert LAYOUTS == TRACK_LAYOUTS
    assert (MAX_SHOWN, ANIMATE_FPS) == (tracks.MAX_SHOWN, tracks.ANIMATE_FPS)
