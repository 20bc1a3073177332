"""Every number the seed paper gives, in one place: what the project reproduces and beats.

Errors in nm as (e_max, e_mean, sigma) over the whole spiral unless noted; Table 1 is the mean
normal angle error in degrees. The tables are cited from the paper (see the project's
``seed/paper.md``); the reproductions are :mod:`tpkern.paper.validation` and
:mod:`tpkern.paper.report`.
"""

# The seed paper's figures (nm): Table 2 (z0, 4E6, linear, rho >= 0.5 mm) and Table 3 (z1,
# linear). Keys: (surface, parameter, points).
SEED_TABLES = {
    ("z0", 2.0, 4e6): (0.1051, 0.0015, 0.0005),
    ("z0", 5.0, 4e6): (0.6611, 0.0096, 0.0304),
    ("z0", 10.0, 4e6): (3.9002, 0.0390, 0.1302),
    ("z1", 3.0, 2.5e5): (209.3377, 70.3936, 49.6146),
    ("z1", 3.0, 1e6): (52.2725, 17.7716, 12.4963),
    ("z1", 3.0, 4e6): (13.0668, 4.3925, 3.0956),
    ("z1", 3.0, 16e6): (3.2657, 1.0981, 0.7736),
    ("z1", 1.0, 2.5e5): (69.7992, 24.2664, 16.8613),
    ("z1", 1.0, 1e6): (17.4218, 6.1277, 4.2409),
    ("z1", 1.0, 4e6): (4.3554, 1.5153, 1.0514),
    ("z1", 1.0, 16e6): (1.0885, 0.3789, 0.2628),
    ("z1", 0.1, 2.5e5): (6.9807, 2.5928, 1.7739),
    ("z1", 0.1, 1e6): (1.7422, 0.6543, 0.4452),
    ("z1", 0.1, 4e6): (0.4355, 0.1618, 0.1106),
    ("z1", 0.1, 16e6): (0.1089, 0.0405, 0.0277),
}

TABLE1 = {  # seed Table 1, mean angle error in degrees
    "Cartesian, plane fit, k_n = 5": 4.1599e-5,
    "Cartesian, plane fit, k_n = 6": 2.7813e-2,
    "Halton, plane fit, k_n = 5": 9.1058e-2,
    "Cartesian from spiral dr = ds = 8.7 um, plane fit, k_n = 13": 1.5988e-3,
    "spiral dr = ds = 8.7 um, triangulation-weighted": 3.2871e-3,
    "spiral dr = 0.15 mm, ds = 1 um (skewed), triangulation-weighted": 4.7944e-2,
}
TABLE4 = {2.5e5: (47.3583, 0.9630, 3.3561), 1e6: (11.8068, 0.1399, 0.6386),
          4e6: (2.8261, 0.0206, 0.1206), 16e6: (0.6407, 0.0032, 0.0232)}
TABLE5 = {"Cartesian": (2.8261, 0.0206, 0.1206), "Halton": (834.7151, 2.0949, 2.9579),
          "Cartesian from spiral": (3.0878, 0.8819, 0.5720),
          "spiral, triangulation-weighted": (1.8476, 0.2421, 0.2433)}
