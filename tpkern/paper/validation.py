"""Reproduction of the seed paper's Tables 2 and 3 (linear interpolation, disc-12 clouds)."""
from __future__ import annotations

import numpy as np

from ..pipeline.memory import generate_toolpath
from ..surfaces.analytic import CosineSurface
from ..types import Spiral, Tool
from .accuracy import path_errors, z0_cloud, z0_tool_center_height, z1_cloud
from .tables import SEED_TABLES

TABLE2_ALPHAS = (2.0, 5.0, 10.0)
TABLE3_BS = (3.0, 1.0, 0.1)
EXCLUDED_RADIUS_Z0 = 0.5  # mm: the seed leaves rho < 0.5 mm out for the tilted plane


def validate_case(surface: str, parameter: float, n_points: float, progress=None) -> dict:
    """One row: the tool path of a seed test cloud against its exact path (nm)."""
    tool = Tool(radius=1.0)
    spiral = Spiral(r_out=10.0, feed=0.01, angle_step=1.0)
    if surface == "z0":
        cloud = z0_cloud(parameter, n_points)
    else:
        cloud = z1_cloud(parameter, n_points, tool_radius=tool.radius)
    path = generate_toolpath(cloud, tool=tool, spiral=spiral, interp="linear",
                             progress=progress)
    if surface == "z0":
        exact = z0_tool_center_height(path.x, path.y, parameter, tool.radius)
        mask = np.hypot(path.x, path.y) >= EXCLUDED_RADIUS_Z0
    else:
        exact = CosineSurface(parameter).height(path.x, path.y)
        mask = None
    row = {"surface": surface, "parameter": parameter, "points": int(len(cloud)),
           "nominal_points": n_points, **path_errors(path.z, exact, mask)}
    paper = SEED_TABLES.get((surface, parameter, n_points))
    row["paper"] = dict(zip(("e_max", "e_mean", "sigma"), paper)) if paper else None
    row["seconds"] = path.stats.seconds_total
    return row


def validate_tables(n_points: float = 2.5e5, progress=None) -> list[dict]:
    """Table 2 (z0, alpha = 2/5/10 deg) and Table 3 (z1, b = 3/1/0.1) at ``n_points``."""
    rows = [validate_case("z0", a, n_points, progress) for a in TABLE2_ALPHAS]
    rows += [validate_case("z1", b, n_points, progress) for b in TABLE3_BS]
    return rows
