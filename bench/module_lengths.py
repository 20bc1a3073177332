"""The longest modules and functions of a package, in lines: the house's size at a glance.

    python bench/module_lengths.py [tpkern]
"""
from __future__ import annotations

import ast
import sys
from pathlib import Path


def main(root: Path) -> None:
    modules, functions, definitions = [], [], []
    for path in sorted(root.rglob("*.py")):
        text = path.read_text()
        name = str(path.relative_to(root.parent))
        tree = ast.parse(text)
        modules.append((len(text.splitlines()), name))
        definitions.append((sum(isinstance(node, (ast.FunctionDef, ast.ClassDef))
                                for node in tree.body), name))
        functions += [(node.end_lineno - node.lineno + 1, f"{name}:{node.name}")
                      for node in ast.walk(tree)
                      if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))]
    print(f"{len(modules)} modules, {len(list(root.glob('*.py')))} at the top of {root}/")
    for title, rows in (("longest modules", modules), ("longest functions", functions),
                        ("most top-level definitions", definitions)):
        print(title + ":")
        for n, name in sorted(rows, reverse=True)[:5]:
            print(f"  {n:5d}  {name}")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "tpkern"))
