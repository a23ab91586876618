"""The tapered shipped shapes (issue 30, item 3): scripts/make_objects.py rebuilds the cup and the
flower pot byte for byte (frustums: convex hulls, no booleans nor CoACD, so fast), and they stand
on their narrow ends with their walls leaning out by 7.8° and 9.5°."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from graspsim.model_files import OBJECTS_DIR, SHIPPED_OBJECTS, object_spec

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "make_objects.py"
#: name -> (bottom diameter, top diameter, height, mass) as documented (docs/usage.md).
FRUSTUMS = {"cup": (0.06, 0.09, 0.11, 0.15), "flower_pot": (0.10, 0.14, 0.12, 0.4)}


def _make_objects():
    spec = importlib.util.spec_from_file_location("make_objects", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _files(folder: Path) -> dict[str, bytes]:
    return {
        str(path.relative_to(folder)): path.read_bytes()
        for path in sorted(folder.rglob("*"))
        if path.is_file()
    }


@pytest.mark.parametrize("name", list(FRUSTUMS))
def test_the_script_rebuilds_a_frustum_byte_for_byte(name, tmp_path):
    out = tmp_path / "models" / "objects"
    xml = _make_objects().write_shape(name, out)
    assert xml == out / name / f"{name}.xml"
    assert SHIPPED_OBJECTS[name] == OBJECTS_DIR / name / f"{name}.xml"
    assert _files(out / name) == _files(OBJECTS_DIR / name)


@pytest.mark.parametrize("name", list(FRUSTUMS))
def test_a_frustum_stands_on_its_narrow_end(name):
    bottom, top, height, mass = FRUSTUMS[name]
    spec = object_spec(name)
    assert spec.half_height == pytest.approx(height / 2, abs=1e-6)
    assert spec.radius == pytest.approx(top / 2, abs=1e-6)
    assert np.allclose(spec.major_axis, (0.0, 0.0, 1.0))
    folder = OBJECTS_DIR / name / "assets"
    assert sorted(path.name for path in folder.iterdir()) == [
        f"{name}_piece_0.obj",
        f"{name}_visual.obj",
    ]  # convex: one collision piece
    vertices = np.array(
        [
            [float(x) for x in line.split()[1:]]
            for line in (folder / f"{name}_piece_0.obj").read_text().splitlines()
            if line.startswith("v ")
        ]
    )
    # Body frame at the resting centre: the narrow rim on the table (z = -height / 2).
    rims = {
        round(z, 6): np.hypot(*vertices[np.isclose(vertices[:, 2], z), :2].T).max()
        for z in (-height / 2, height / 2)
    }
    assert list(rims.values()) == pytest.approx([bottom / 2, top / 2], abs=1e-6)
    xml = (OBJECTS_DIR / name / f"{name}.xml").read_text()
    assert f'mass="{mass:g}"' in xml
