"""The install ships its models: the MJCF files are package data of ``graspsim.models`` (the
repository's ``models/``), found through the installed package, and a built wheel carries them and
every module of the source tree. (CI also installs the wheel in a fresh venv and runs a trial:
``.ci/run``.)"""

from __future__ import annotations

import importlib.metadata
import shutil
import subprocess
import sys
import tomllib
import zipfile
from importlib import resources
from pathlib import Path
from xml.etree import ElementTree

import pytest

from graspsim.model_files import MODELS_DIR, MODELS_PACKAGE, OBJECTS, checkout_root

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
SETUPTOOLS = PYPROJECT["tool"]["setuptools"]


def _package_folder(package: str, root: Path = ROOT) -> Path:
    """The source folder of ``package`` under pyproject.toml's package-dir mapping."""
    mapped = SETUPTOOLS.get("package-dir", {})
    parts = package.split(".")
    for i in range(len(parts), 0, -1):
        prefix = ".".join(parts[:i])
        if prefix in mapped:
            return root / mapped[prefix] / Path(*parts[i:])
    return root / Path(*parts)


def _model_files(root: Path = ROOT) -> set[str]:
    """The files of models/ (paths relative to it) that the package-data globs ship."""
    models = root / "models"
    return {
        path.relative_to(models).as_posix()
        for glob in SETUPTOOLS["package-data"][MODELS_PACKAGE]
        for path in models.glob(glob)
        if path.is_file()
    }


def _needed_model_files(root: Path = ROOT) -> set[str]:
    """What the scene needs of models/: every MJCF file and every asset file one references
    (relative to the compiler's meshdir/texturedir/assetdir)."""
    models = root / "models"
    needed = set()
    for mjcf in models.rglob("*.xml"):
        needed.add(mjcf.relative_to(models).as_posix())
        root = ElementTree.parse(mjcf).getroot()
        compiler = {key: value for c in root.iter("compiler") for key, value in c.attrib.items()}
        for element in root.iter():
            if "file" not in element.attrib or element.tag in ("include", "model"):
                continue
            kind = "texturedir" if element.tag == "texture" else "meshdir"
            folder = compiler.get(kind, compiler.get("assetdir", ""))
            path = mjcf.parent / folder / element.attrib["file"]
            needed.add(path.resolve().relative_to(models.resolve()).as_posix())
    return needed


def test_the_package_list_names_every_package_of_the_source_tree() -> None:
    """pyproject.toml lists the packages explicitly (find cannot add the mapped
    graspsim.models): a new subpackage must be added there or the wheel lacks it."""
    listed = set(SETUPTOOLS["packages"])
    found = {MODELS_PACKAGE}
    for top in ("graspsim", "controllers", "experiments"):
        for init in (ROOT / top).rglob("__init__.py"):
            found.add(".".join(init.parent.relative_to(ROOT).parts))
    assert not found - listed, (
        f"add {sorted(found - listed)} to [tool.setuptools] packages in pyproject.toml"
    )
    assert not listed - found, f"{sorted(listed - found)} listed in pyproject.toml do not exist"
    assert all((_package_folder(p) / "__init__.py").is_file() for p in listed)


def test_the_models_are_found_through_the_installed_package() -> None:
    assert MODELS_DIR == ROOT / "models", "an editable install of this checkout is expected"
    try:
        folder = resources.files(MODELS_PACKAGE)
    except ModuleNotFoundError:
        pytest.fail("graspsim.models is not installed: reinstall (pip install -e . --no-deps)")
    assert folder == MODELS_DIR
    assert checkout_root() == ROOT
    assert {
        "world.xml",
        "wam_bhand/wam_bhand.xml",
        "wam_bhand/scene.xml",
        "table/table.xml",
    } <= _model_files()
    missing = _needed_model_files() - _model_files()
    assert not missing, f"the package-data globs of pyproject.toml miss {sorted(missing)}"
    assert all(
        spec.xml.parent == MODELS_DIR / "objects" / name and spec.xml.is_file()
        for name, spec in OBJECTS.items()
    )


def _setuptools_version() -> tuple[int, ...] | None:
    try:
        version = importlib.metadata.version("setuptools")
    except importlib.metadata.PackageNotFoundError:
        return None
    return tuple(int(part) for part in version.split(".")[:2] if part.isdigit())


def test_the_wheel_carries_the_models_and_every_module(tmp_path: Path) -> None:
    required = PYPROJECT["build-system"]["requires"]
    assert required == ["setuptools>=68"], "update this test's build check"
    version = _setuptools_version()
    if version is None or version < (68,):
        pytest.skip(f"building needs setuptools>=68 in this environment (found {version})")
    # Build from a copy of what the build reads, not in the checkout: an in-place build writes
    # build/ and *.egg-info there (concurrent runs would race) and a stale build/lib could
    # hide a missing file. What the wheel must hold is read from the copy (others may be
    # adding files to the checkout meanwhile).
    source = tmp_path / "source"
    source.mkdir()
    for name in ("pyproject.toml", PYPROJECT["project"]["readme"], "MANIFEST.in"):
        if (ROOT / name).is_file():
            shutil.copy2(ROOT / name, source / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for package in sorted(SETUPTOOLS["packages"]):  # parents first
        folder = _package_folder(package)
        target = source / folder.relative_to(ROOT)
        if not target.exists():
            shutil.copytree(folder, target, ignore=ignore)
    wheels = tmp_path / "wheels"
    build = ["wheel", str(source), "--no-deps", "--no-build-isolation", "--no-index"]
    result = subprocess.run(
        [sys.executable, "-m", "pip", *build, "-q", "-w", str(wheels)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    (wheel,) = wheels.glob("graspsim-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        for name in sorted(_model_files(source) | _needed_model_files(source)):
            member = f"graspsim/models/{name}"
            assert member in names, f"{member} missing from the wheel"
            assert archive.read(member) == (source / "models" / name).read_bytes()
    assert "graspsim/models/__init__.py" in names
    assert not any(name.startswith("models/") for name in names), "models/ is not top-level"
    for package in SETUPTOOLS["packages"]:
        for module in _package_folder(package, source).glob("*.py"):
            member = "/".join([*package.split("."), module.name])
            assert member in names, f"{member} missing from the wheel"
