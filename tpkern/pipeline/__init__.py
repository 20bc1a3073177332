"""The pipelines that run the method: in memory and tiled, with one assembly of the path."""
