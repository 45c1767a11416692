"""Run a snippet of benchmark code against another git commit of this repository, for side-by-side timings.

The commit is checked out into a temporary worktree and ``code`` runs there in a fresh interpreter with that
tree first on the path, so old and new paths are timed by the same script in one run (``train_speed.py``,
``speed.py``: the machine is noisy, ratios within one run are what counts). A library for those two, not a command:

    from git_ref import run_at_ref
    words = run_at_ref("4b77cc9", "import sys; sys.path.insert(0, '{root}'); print(...)")   # {root}: the old tree
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# `pip install -e` installs a meta-path finder that maps `g1fall` to this checkout: a module the old tree lacks
# (g1fall.learn in a tree before the layered layout) would be imported from this tree instead of failing, and the
# old tree's code would run ours. The child drops it, so the old tree's modules are the only ones found.
UNHOOK = ("import sys\nsys.meta_path[:] = [f for f in sys.meta_path "
          "if not getattr(f, '__module__', '').startswith('__editable__')]\n")


def run_at_ref(ref: str, code: str) -> list[str]:
    """Run ``code`` (a string with ``{root}`` for the old tree's path) at git ``ref``; returns the words of its
    last printed line."""
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "old"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), ref], check=True,
                       capture_output=True)
        try:
            out = subprocess.run([sys.executable, "-c", UNHOOK + code.replace("{root}", str(tree))], capture_output=True,
                                 text=True, cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)})
            if out.returncode:
                raise RuntimeError(f"benchmark at {ref} failed: {out.stderr.strip().splitlines()[-1]}")
            return out.stdout.strip().splitlines()[-1].split()
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], capture_output=True)
