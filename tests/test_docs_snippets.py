"""Every Python snippet in the README and docs/ runs as written (issue 32).

Each page's ``python`` blocks run in order in one fresh interpreter (a later block may use an
earlier one's names, as a reader would run them), in a temporary folder so the files they save
land there, with the repository on the path and torch on one thread. A block right after an
HTML comment ``<!-- snippet: not run ... -->`` is left out and must say why; the test lists them
so one cannot slip in unnoticed.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted(p.relative_to(ROOT).as_posix() for p in [ROOT / "README.md", *ROOT.glob("docs/**/*.md")])
BLOCK = re.compile(r"(<!-- snippet: not run [^>]*-->\n)?^( *)```python\n(.*?)^\2```", re.S | re.M)
#: The blocks the tests do not run, by page: each needs what a test machine does not have.
NOT_RUN = {"docs/distributed.md": 1}
#: What a page's snippets read that an earlier command of the page wrote (here: made small).
BEFORE = {
    "docs/training.md": ["-m", "marl.app.cli", "train", "warehouse", "--algo", "iql", "--layout", "tiny", "--robots", "1",
                         "--steps", "500", "--eval-episodes", "1", "--gif-steps", "2", "--no-progress", "--out", "runs/garment-ppo"],
}


def blocks(page: str) -> tuple[list[str], int]:
    """(the page's blocks to run, how many it marks as not run)."""
    found = BLOCK.findall((ROOT / page).read_text())
    return [textwrap.dedent(code) for mark, _, code in found if not mark], sum(1 for mark, _, _ in found if mark)


def test_pages_with_snippets_are_found_and_only_the_listed_blocks_are_left_out():
    assert "README.md" in PAGES and "docs/mdp.md" in PAGES
    assert {page: blocks(page)[1] for page in PAGES if blocks(page)[1]} == NOT_RUN


@pytest.mark.parametrize("page", [page for page in PAGES if blocks(page)[0]])
def test_every_snippet_of_the_page_runs(page, tmp_path):
    code = "import torch\ntorch.set_num_threads(1)\n" + "\n".join(blocks(page)[0])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]), "MPLBACKEND": "Agg"}
    if page in BEFORE:
        made = subprocess.run([sys.executable, *BEFORE[page]], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
        assert made.returncode == 0, made.stderr
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, f"{page}:\n{result.stderr[-3000:]}"
