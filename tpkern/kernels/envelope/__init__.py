"""The nose's no-gouge envelope over one-sided local fits (a drop cutter), in Taichi kernels.

One module a concern, each importing only those above it:

- :mod:`.cubic_terms`: the fits' cubic, its Cholesky solve, a fit's height;
- :mod:`.stencil`: a square lattice's 21-point stencil, whose fit needs no solve;
- :mod:`.flank_fits`: ``flank_jets``, every point's fit and residual (smooth or kinked);
- :mod:`.flank_maps`: the rasters of nearest smooth points and of other flanks at the gaps;
- :mod:`.nose`: the nose's height over a fit, and its maximum by golden-section search;
- :mod:`.corners`: ridge, valley or step, a step's side, a ridge's corner made exact;
- :mod:`.heights`: ``envelope_heights`` and ``kinked_rows``, the kernels the method calls.
"""
