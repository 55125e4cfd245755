"""The simulator loads without the mesh libraries: a GPU machine running saved hearts needs
only NumPy, SciPy and Warp (the geometry package imports pyvista/trimesh on first use)."""

import subprocess
import sys

MESH_LIBRARIES = ("pyvista", "vtk", "trimesh", "pyacvd", "pymeshfix")


def test_simulator_imports_without_mesh_libraries() -> None:
    modules = [
        "mech2ep.geometry.labels",
        "mech2ep.sim.electromechanics",
        "mech2ep.sim.solid_warp",
        "mech2ep.sim.ep",
        "mech2ep.sim.ep_warp",
    ]
    code = (
        f"import sys; import {', '.join(modules)}; "
        f"print(sorted(m for m in {MESH_LIBRARIES!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_geometry_names_still_resolve() -> None:
    """The lazy package exports what it did: every name of __all__ resolves."""
    import mech2ep.geometry as geometry

    for name in geometry.__all__:
        assert getattr(geometry, name) is not None
    assert geometry.Heart.__module__ == "mech2ep.geometry.heart"
