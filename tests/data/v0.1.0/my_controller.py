# my_controller.py
from tpkern import hookimpl
from tpkern.dialects import NCDialect, machine_axes


class MyController(NCDialect):
    name = "my-controller"            # what --dialect takes
    description = "X,Z,C rows for my controller"
    suffix = ".txt"

    def write(self, path, stream, *, options):
        x, z, c = machine_axes(path, options)   # signs, Z reference and offset applied
        d = options.decimals
        for row in zip(x, z, c):
            stream.write(",".join(f"{v:.{d}f}" for v in row) + "\n")


@hookimpl
def register_nc_dialects():
    return [MyController]
