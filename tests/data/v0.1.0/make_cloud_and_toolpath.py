"""Written by tpkern 0.1.0 (commit 1c5a9f7): a gridded cloud store with a dropout, its tool
path as a store and as CSV, and the arrays they hold as .npy for the comparison."""
import sys
from pathlib import Path

import numpy as np

import tpkern
from tpkern.examples import sample_cloud
from tpkern.io import write_cloud, write_toolpath
from tpkern.surfaces import Sphere

out = Path(sys.argv[1])
cloud = sample_cloud(Sphere(20.0), grid="cartesian", aperture=2.0, spacing=0.1)
cloud.points[100, 2] = np.nan  # a dropout, as an interferometer writes it
write_cloud(cloud, out / "cloud.zarr")
np.save(out / "cloud_points.npy", cloud.points)
path = tpkern.generate_toolpath(cloud, tool=tpkern.Tool(radius=0.5),
                               spiral=tpkern.Spiral(r_out=1.5, feed=0.1, angle_step=10.0))
write_toolpath(path, out / "toolpath.zarr")
write_toolpath(path, out / "toolpath.csv")
np.save(out / "toolpath_columns.npy", np.column_stack(list(path.columns().values())))
print(tpkern.__version__, cloud.points.shape, cloud.grid, len(path.x))
