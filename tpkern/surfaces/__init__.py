"""Analytic surfaces and the point sets they are sampled on: the exact references every numeric
step is tested against (:mod:`.analytic`), the apertures' grids, Halton sets and spiral scans
(:mod:`.sampling`), and the named examples ``tpkern surface`` builds (:mod:`.examples`)."""
from . import analytic, sampling

__all__ = ["analytic", "sampling"]
