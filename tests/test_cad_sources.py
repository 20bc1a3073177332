"""CAD exports: XYZ, PLY and STL vertices, analytic surface definitions; units."""
import numpy as np
import pytest

from tpkern.errors import CloudFormatError
from tpkern.surfaces.analytic import EvenAsphere
from tpkern.testing.conformance import GridSourceTests
from tpkern_plugins.sources.cad_export import (
    PLYSource,
    STLSource,
    SurfaceDefinitionSource,
    XYZSource,
)

POINTS = np.array([[0.0, 0.0, 0.5], [1.0, 0.0, 0.25], [0.0, 1.0, -0.125], [1.0, 1.0, 2.0]])


class TestXYZ(GridSourceTests):
    source_class = XYZSource

    def make_file(self, tmp_path):
        path = tmp_path / "part.asc"
        rows = (" ".join(repr(float(v)) for v in p) for p in POINTS)
        path.write_text("# exported\n" + "\n".join(rows))
        return path, POINTS


def ascii_ply(path, pts):
    header = ["ply", "format ascii 1.0", f"element vertex {len(pts)}", "property double x",
              "property double y", "property double z", "end_header"]
    path.write_text("\n".join(header + [" ".join(repr(float(v)) for v in p) for p in pts]) + "\n")
    return path


class TestPLY(GridSourceTests):
    source_class = PLYSource

    def make_file(self, tmp_path):
        return ascii_ply(tmp_path / "part.ply", POINTS), POINTS


def ascii_stl(path, triangles):
    lines = ["solid part"]
    for tri in triangles:
        lines += ["facet normal 0 0 1", "outer loop"]
        lines += [f"vertex {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in tri]
        lines += ["endloop", "endfacet"]
    path.write_text("\n".join(lines + ["endsolid part"]) + "\n")
    return path


class TestSTL(GridSourceTests):
    source_class = STLSource

    def make_file(self, tmp_path):
        path = ascii_stl(tmp_path / "part.stl", [POINTS[[0, 1, 3]], POINTS[[0, 3, 2]]])
        # numpy-stl stores float32: the points are exact in float32 here; unique, sorted
        return path, np.unique(POINTS, axis=0)


class TestSurfaceDefinition(GridSourceTests):
    source_class = SurfaceDefinitionSource

    def make_file(self, tmp_path):
        path = tmp_path / "asphere.toml"
        path.write_text('units = "mm"\n[surface]\ntype = "asphere"\nradius = -40.0\n'
                        'conic = -0.5\na4 = 2e-6\n[sampling]\ngrid = "cartesian"\n'
                        'aperture = 2.0\nspacing = 0.1\n')
        from tpkern.surfaces.sampling import cartesian_disc

        xy, _ = cartesian_disc(2.0, spacing=0.1)
        return path, EvenAsphere(-40.0, -0.5, (2e-6,)).sample(xy)


def test_units_are_converted_and_unknown_units_refused(tmp_path):
    path = ascii_ply(tmp_path / "um.ply", POINTS * 1000.0)
    assert np.allclose(PLYSource().open(path, units="um").points, POINTS, rtol=1e-15)
    with pytest.raises(CloudFormatError, match="unknown units 'furlong'") as info:
        PLYSource().open(path, units="furlong")
    assert "um.ply" in str(info.value)


@pytest.mark.parametrize("source, name, content, message", [
    (PLYSource, "bad.ply", "ply\nformat ascii 1.0\nend_header\n", "no vertex element"),
    (STLSource, "bad.stl", "this is not an STL", "bad.stl"),
    (SurfaceDefinitionSource, "bad.toml", "units = 'mm'\n[surface]\nradius = 3\n", "lacks 'type'"),
    (SurfaceDefinitionSource, "what.toml", "[surface]\ntype = 'torus'\n", "unknown surface"),
    (SurfaceDefinitionSource, "m.toml", "units = 'parsec'\n", "unknown units"),
])
def test_bad_cad_files(tmp_path, source, name, content, message):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(CloudFormatError, match=message):
        source().open(path)
