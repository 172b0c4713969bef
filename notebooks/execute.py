"""Execute the notebooks headless and write them as .ipynb files with their outputs (figures).

    docker/run python3 notebooks/execute.py [NAME.py ...]     (default: all four)

The .ipynb files are written next to the .py sources (they are not tracked: notebooks/.gitignore)
and can be opened in any Jupyter or in VS Code on the host. Needs only what bpf's environment
already has: jupytext, nbclient, ipykernel.
"""

import os
import sys
import time
from pathlib import Path

import jupytext
import nbclient
import nbformat

HERE = Path(__file__).resolve().parent


def main(names: list[str]) -> None:
    paths = [HERE / Path(n).name for n in names] or sorted(HERE.glob("[0-9][0-9]_*.py"))
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(HERE.parent), env.get("PYTHONPATH")) if p)
    for path in paths:
        start = time.perf_counter()
        nb = jupytext.read(path)
        nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                resources={"metadata": {"path": str(HERE)}}).execute(env=env)
        out = path.with_suffix(".ipynb")
        nbformat.write(nb, out)
        print(f"{out.relative_to(HERE.parent)}: executed in {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
