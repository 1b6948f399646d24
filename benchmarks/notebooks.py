"""Wall time of each worked notebook of examples/notebooks, run top to bottom as its test runs it.

Each notebook runs in a fresh kernel (nbclient) in its own temporary working directory; the
time includes the kernel's start and every import.  Prints one line per notebook, the total
and the load average before and after, then one JSON line.  The suite marks the notebook runs
slow (``tests/test_notebooks.py``) because together they exceed half a minute.

    python benchmarks/notebooks.py [NOTEBOOK ...]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load() -> str:
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("notebooks", nargs="*", type=Path, help="default: every examples/notebooks/*.ipynb")
    args = p.parse_args(argv)
    try:
        import nbclient
        import nbformat
    except ImportError:
        print("notebooks: nbclient and nbformat are test dependencies: pip install '.[test]'", file=sys.stderr)
        return 2
    paths = args.notebooks or sorted((ROOT / "examples" / "notebooks").glob("*.ipynb"))
    print(load())
    times = {}
    for path in paths:
        nb = nbformat.read(path, as_version=4)
        with tempfile.TemporaryDirectory() as cwd:
            start = time.perf_counter()
            nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": cwd}}).execute()
            times[path.name] = time.perf_counter() - start
        print(f"{path.name:34s} {times[path.name]:6.1f} s")
    print(f"{'total':34s} {sum(times.values()):6.1f} s; {load()}")
    print(json.dumps({"seconds": times, "total_s": sum(times.values())}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
