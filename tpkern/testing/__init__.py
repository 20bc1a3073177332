"""Test helpers shipped with tpkern: NumPy/SciPy twins of every kernel, and pytest fixtures."""
