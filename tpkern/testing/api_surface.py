"""The public surface as data: every name ``tpkern`` and ``tpkern.plugin`` export (their
``__all__``), with its kind and signature, and for a class its public members'.

``tests/test_api.py`` compares today's surface with the one recorded for the last release
(``tests/data/api/<version>.json``): a removed name or a changed signature fails until the
record and CHANGELOG.md say so. After a deliberate change::

    python -m tpkern.testing.api_surface --write tests/data/api/0.2.0.json
"""
from __future__ import annotations

import importlib
import inspect
import json
import sys
from pathlib import Path

PUBLIC_MODULES = ("tpkern", "tpkern.plugin")


def _signature(obj) -> str:
    try:
        return str(inspect.signature(obj))
    except (TypeError, ValueError):  # builtins, some C types
        return "(...)"


def _member(cls, name: str) -> str:
    raw = inspect.getattr_static(cls, name)
    if isinstance(raw, property):
        return "property"
    if isinstance(raw, (staticmethod, classmethod)) or inspect.isfunction(raw):
        return "method" + _signature(getattr(cls, name))
    return "attribute"


def describe(obj) -> dict:
    """One exported object: its kind, signature, and a class's public members."""
    if inspect.ismodule(obj):
        return {"kind": "module"}
    if inspect.isclass(obj):
        members = {n: _member(obj, n) for n in dir(obj) if not n.startswith("_")}
        return {"kind": "class", "signature": _signature(obj),
                "bases": [b.__name__ for b in obj.__mro__[1:] if b is not object],
                "members": members}
    if callable(obj):
        return {"kind": "function", "signature": _signature(obj)}
    return {"kind": "value", "type": type(obj).__name__}


def surface() -> dict:
    """``{"tpkern.Cloud": {...}, "tpkern.plugin.NCDialect": {...}, ...}``."""
    found = {}
    for module_name in PUBLIC_MODULES:
        module = importlib.import_module(module_name)
        for name in sorted(module.__all__):
            entry = describe(getattr(module, name))
            if name == "__version__":
                entry = {"kind": "value", "type": "str"}  # its value changes every release
            found[f"{module_name}.{name}"] = entry
    return found


def differences(recorded: dict, today: dict) -> list[str]:
    """What changed, one line each: removed, added, changed."""
    lines = [f"removed: {name}" for name in sorted(set(recorded) - set(today))]
    lines += [f"added: {name}" for name in sorted(set(today) - set(recorded))]
    for name in sorted(set(recorded) & set(today)):
        old, new = recorded[name], today[name]
        if old == new:
            continue
        if old.get("kind") == new.get("kind") == "class":
            gone = sorted(set(old["members"]) - set(new["members"]))
            lines += [f"removed: {name}.{m}" for m in gone]
            lines += [f"changed: {name}.{m}: {old['members'][m]} -> {new['members'][m]}"
                      for m in sorted(set(old["members"]) & set(new["members"]))
                      if old["members"][m] != new["members"][m]]
            lines += [f"added: {name}.{m}"
                      for m in sorted(set(new["members"]) - set(old["members"]))]
            if old.get("signature") != new.get("signature"):
                lines.append(f"changed: {name}: {old.get('signature')} -> "
                             f"{new.get('signature')}")
        else:
            lines.append(f"changed: {name}: {old} -> {new}")
    return lines


def main(argv: list[str]) -> int:
    """``--write FILE`` records today's surface; ``--check FILE`` prints the differences
    from a record and exits 1 where there are any."""
    if len(argv) != 2 or argv[0] not in ("--write", "--check"):
        print(__doc__)
        return 2
    path = Path(argv[1])
    if argv[0] == "--write":
        path.write_text(json.dumps(surface(), indent=1, sort_keys=True) + "\n")
        return 0
    lines = differences(json.loads(path.read_text()), surface())
    print("\n".join(lines) or "the public surface is the recorded one")
    return 1 if lines else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
