"""Built-in grid sources: interferometer files, CAD exports, spiral probe scans."""
