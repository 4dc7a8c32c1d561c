"""Packaging: the HRP-4 description ships inside ``jis_gym`` as package data.

The description has one copy in the repository, ``robots/hrp4/hrp4.urdf``. ``pyproject.toml``
maps the package ``jis_gym.robots`` onto the folder ``robots/``, so that ``pip install .``, a
wheel and ``pip install -e .`` all carry it, and :func:`jis_gym.robot.description.urdf_path`
finds it through :mod:`importlib.resources` from any working directory.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from importlib import resources
from pathlib import Path
from typing import NoReturn

import pytest

from jis_gym.robot import description

REPO = Path(__file__).resolve().parents[1]
REPO_URDF = REPO / "robots" / "hrp4" / "hrp4.urdf"


def test_urdf_path_resolves_through_package_data(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("JIS_GYM_ROBOTS", raising=False)
    package_dir = Path(str(resources.files("jis_gym.robots")))
    path = description.urdf_path()
    assert path == package_dir / "hrp4" / "hrp4.urdf"
    assert path.is_file()
    # The installed file is the repository's one copy (the same file after an editable install).
    assert path.read_bytes() == REPO_URDF.read_bytes()


def test_environment_variable_overrides_package_data(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    (tmp_path / "hrp4").mkdir()
    shutil.copy(REPO_URDF, tmp_path / "hrp4" / "hrp4.urdf")
    monkeypatch.setenv("JIS_GYM_ROBOTS", str(tmp_path))
    assert description.urdf_path() == tmp_path / "hrp4" / "hrp4.urdf"


def test_missing_description_names_the_override(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("JIS_GYM_ROBOTS", str(tmp_path))
    with pytest.raises(FileNotFoundError, match="JIS_GYM_ROBOTS"):
        description.urdf_path()


def test_uninstalled_checkout_reads_its_robots_folder(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without ``jis_gym.robots`` (``PYTHONPATH=.``, no install) the checkout's folder is read."""

    def no_package(name: str) -> NoReturn:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)

    monkeypatch.delenv("JIS_GYM_ROBOTS", raising=False)
    monkeypatch.setattr(description.resources, "files", no_package)
    assert description.urdf_path() == REPO_URDF


@pytest.mark.slow
def test_wheel_ships_the_description_and_every_module(tmp_path: Path) -> None:
    """Build the sdist and the wheel from it, as ``.ci/run`` does, and look inside the wheel.

    ``python -m build`` builds the wheel from the unpacked sdist in a temporary folder, so
    the sdist is checked too and no ``build/`` folder is left in the working tree (as
    ``pip wheel .`` would).
    """
    pytest.importorskip("build")
    result = subprocess.run(
        [sys.executable, "-m", "build", "--outdir", str(tmp_path), str(REPO)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, (result.stdout + result.stderr)[-4000:]
    (wheel,) = tmp_path.glob("jis_gym-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        assert archive.read("jis_gym/robots/hrp4/hrp4.urdf") == REPO_URDF.read_bytes()
    assert {"jis_gym/robots/__init__.py", "jis_gym/robots/hrp4/README.md"} <= names
    # The package list in pyproject.toml is written by hand: it must miss no subpackage.
    modules = {path.relative_to(REPO).as_posix() for path in (REPO / "jis_gym").rglob("*.py")}
    assert modules <= names, f"modules missing from the wheel: {sorted(modules - names)}"
    # Everything lives under jis_gym/: no top-level robots package next to it.
    assert all(name.startswith(("jis_gym/", "jis_gym-")) for name in names), sorted(names)
