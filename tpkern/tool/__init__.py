"""The tool as measured: its cutting edge (:mod:`.edge`). The nominal tool, radius and rake
angle, is :class:`tpkern.types.Tool`; what the path makes of the edge is
:mod:`tpkern.method.tool_edge`."""
