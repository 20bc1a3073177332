"""Every dialect's every program form read as its controller reads it: the audit table.

Writes each form with the command line (tpkern.testing.units_audit: X-Z, three-axis at one
speed and timed, passes joined and a program each, the rotary buffer, the FTS base program,
Power PMAC under FeedTime 1000 and 60000 ms), reads it back with
tpkern.testing.program_units (and LinuxCNC's rs274 where installed) and prints a Markdown
table: dialect, form, word, what the controller reads, what was asked, equal.

    python bench/units_audit.py [--out FOLDER]
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from tpkern.testing.units_audit import audit, table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="keep the programs here (default: a "
                        "temporary folder)")
    args = parser.parse_args()
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        rows = audit(args.out or Path(scratch))
    print(table(rows))
    equal = sum(1 for row in rows if row[-1])
    print(f"\n{equal} of {len(rows)} words read as asked; "
          f"{time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
