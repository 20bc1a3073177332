"""The built-in example `tpkern demo` runs: the seed paper's z1 surface, its tool path, files
and pictures, and the path's error against the exact one."""
from __future__ import annotations


def run_demo(directory, points: float = 2.5e5, b: float = 1.0, progress=None,
             page=None) -> dict:
    """The whole chain on the seed's z1 (b cos(pi x/8) cos(pi y/8)), exact inverse offset for
    a 1 mm nose so that the exact path is known (Z_center = z1): writes the cloud, the tool
    path, a map of its Z and of its error, ``summary.json`` and, with ``page`` (called with
    the folder, the path, its exact heights and the summary: :mod:`tpkern.pages`), its
    ``report.html``; returns the summary."""
    import json
    from pathlib import Path

    from ..io.files import write_cloud, write_toolpath
    from ..pipeline.memory import generate_toolpath
    from ..plots import plot_toolpath_error, plot_toolpath_z
    from ..progress import one_step
    from ..surfaces.analytic import CosineSurface
    from ..types import Cloud, Spiral, Tool
    from .accuracy import path_errors, z1_cloud

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    tool = Tool(radius=1.0)
    cloud = Cloud(z1_cloud(b, points, tool_radius=tool.radius),
                  attrs={"surface": f"z1 b={b} (seed Test B)", "disc_mm": 12.0})
    write_cloud(cloud, directory / "cloud.zarr")
    path = generate_toolpath(cloud, tool=tool, spiral=Spiral(r_out=10.0), progress=progress)
    write_toolpath(path, directory / "toolpath.csv")
    exact = CosineSurface(b).height(path.x, path.y)
    errors = path_errors(path.z, exact)
    plot_toolpath_z(path, directory / "toolpath_z.png", title=f"z1, b = {b} mm")
    plot_toolpath_error(path, exact, directory / "toolpath_error.png",
                        title=f"z1, b = {b} mm, {len(cloud):,} points, {path.stats.interp}")
    files = ["cloud.zarr", "toolpath.csv", "toolpath_z.png", "toolpath_error.png",
             "summary.json"] + (["report.html"] if page is not None else [])
    summary = {"cloud_points": len(cloud), "path_points": len(path), "errors_nm": errors,
               "stats": path.stats.as_dict(), "files": files}
    (directory / "summary.json").write_text(json.dumps(summary, indent=2))
    if page is not None:
        with one_step(progress, "report.html"):
            page(directory, path, exact, summary)
    return summary
