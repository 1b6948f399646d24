"""Clear a notebook's outputs, execution counts and run metadata, so that only its source is committed.

    python scripts/strip_notebook_outputs.py examples/notebooks/*.ipynb      # in place
    python scripts/strip_notebook_outputs.py < run.ipynb > clean.ipynb      # a filter (stdin -> stdout)

As a git clean filter (examples/notebooks/.gitattributes names it), once per clone:

    git config filter.strip-notebook-outputs.clean "python scripts/strip_notebook_outputs.py"

Plain JSON, no Jupyter package needed; the output is written as nbformat writes it (sorted keys,
indent 1), so a clean notebook comes out byte for byte as it went in.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

RUN_METADATA = ("execution", "collapsed", "scrolled", "ExecuteTime")  # cell metadata a run adds


def strip(text: str) -> str:
    """The notebook JSON ``text`` without outputs, execution counts and run metadata."""
    nb = json.loads(text)
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "code":
            cell["outputs"] = []
            cell["execution_count"] = None
        for key in RUN_METADATA:
            cell.get("metadata", {}).pop(key, None)
    metadata = nb.get("metadata", {})
    metadata.pop("widgets", None)
    if "language_info" in metadata:  # a kernel fills in its version, codemirror mode, ...
        metadata["language_info"] = {"name": metadata["language_info"].get("name", "python")}
    return json.dumps(nb, sort_keys=True, indent=1, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("notebooks", nargs="*", type=Path, help="notebooks to strip in place (none: stdin to stdout)")
    args = p.parse_args(argv)
    if not args.notebooks:
        sys.stdout.write(strip(sys.stdin.read()))
        return 0
    for path in args.notebooks:
        try:
            text = path.read_text(encoding="utf-8")
            clean = strip(text)
        except (OSError, ValueError) as e:
            print(f"strip_notebook_outputs: {path}: {e}", file=sys.stderr)
            return 2
        if clean != text:
            path.write_text(clean, encoding="utf-8")
            print(f"stripped {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
