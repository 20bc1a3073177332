"""A third-party tpkern plugin as a package outside tpkern would ship it (tests only)."""
from tpkern import hookimpl
from tpkern.plugin.dialects import NCDialect, machine_axes


class CSVDialect(NCDialect):
    name = "fake-csv"
    description = "comma-separated X,Z,C (a test plugin)"
    suffix = ".txt"

    def write(self, path, stream, *, options):
        x, z, c = machine_axes(path, options)
        d = options.decimals
        for row in zip(x, z, c):
            stream.write(",".join(f"{v:.{d}f}" for v in row) + "\n")


@hookimpl
def register_nc_dialects():
    return [CSVDialect]
