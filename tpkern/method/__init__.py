"""The method's steps, and the one object that says which of them a run takes."""
from .strategy import DEFAULT_NEIGHBOURS, Interpolation, Method, NormalFit, resolve_method

__all__ = ["DEFAULT_NEIGHBOURS", "Interpolation", "Method", "NormalFit", "resolve_method"]
