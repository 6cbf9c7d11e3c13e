"""Mutation testing of the core modules with mutmut (a benchmark: not run by CI).

For each target module, a scratch copy of the repository (``git ls-files``) is made and
``mutmut run`` mutates the module (operators, constants, comparisons, arguments, returns)
and runs the tests that cover each mutant; a mutant is *killed* when a test fails. The
score is killed / (all - no tests - skipped). Surviving mutants are listed so they can be
reviewed by hand: some are equivalent (no test can tell them from the original), the rest
are missing tests.

    pip install mutmut   # (3.x; not a dependency of the package)
    python benchmarks/mutation.py [--targets motion mdp warehouse hide_and_seek] [--limit 1500]

Prints a table and writes ``benchmarks/results/mutation.json``. A module whose run passes
``--limit`` seconds is reported with the mutants it got through.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from marl.files import write_json  # noqa: E402

TARGETS = {
    # (test_warehouse_mdp.py would add its 2-minute simulator sampling to every surviving mutant)
    "motion": ("marl/motion.py", ["tests/test_motion.py", "tests/test_warehouse_dynamics.py"]),
    "mdp": ("marl/mdp.py", ["tests/test_mdp.py", "tests/test_gridworld.py", "tests/test_missed_bugs.py"]),
    "warehouse": ("envs/warehouse/warehouse.py", [
        "tests/test_warehouse_api.py", "tests/test_warehouse_dynamics.py", "tests/test_warehouse_errors.py",
        "tests/test_warehouse_inputs.py", "tests/test_warehouse_determinism.py", "tests/test_warehouse_invariants.py",
        "tests/test_warehouse_physics_limits.py", "tests/test_warehouse_stations.py", "tests/test_frame_legend.py",
        "tests/test_render.py",
    ]),
    "hide_and_seek": ("envs/hide_and_seek/hide_and_seek.py", [
        "tests/test_hide_and_seek_api.py", "tests/test_hide_and_seek_errors.py", "tests/test_hide_and_seek_determinism.py",
        "tests/test_hide_and_seek_invariants.py", "tests/test_hide_and_seek_physics.py", "tests/test_hide_and_seek_vision.py",
        "tests/test_hide_and_seek_geometry.py", "tests/test_hide_and_seek_render.py",
    ]),
}

#: mutmut's progress line: done/total, then killed, no tests, timeout, suspicious, survived, skipped.
PROGRESS = re.compile(r"(\d+)/(\d+)\s+🎉 (\d+) 🫥 (\d+)\s+⏰ (\d+)\s+🤔 (\d+)\s+🙁 (\d+)\s+🔇 (\d+)")


def scratch_copy() -> Path:
    folder = Path(tempfile.mkdtemp(prefix="marl-mutation-"))
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for name in files:
        if name.endswith((".png", ".gif")):
            continue
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, target)
    return folder


def run_target(name: str, limit: float, children: int) -> dict:
    module, tests = TARGETS[name]
    folder = scratch_copy()
    (folder / "setup.cfg").write_text(
        "[mutmut]\npaths_to_mutate = " + module + "\ntests_dir = " + "\n    ".join(tests)
        + "\nalso_copy = envs\n    policies\n    marl\n    benchmarks\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # the mutants, not this tree
    mutmut = str(Path(sys.executable).with_name("mutmut"))
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([mutmut, "run", "--max-children", str(children)], cwd=folder, env=env,
                              capture_output=True, text=True, timeout=limit)
        output, finished = proc.stdout + proc.stderr, True
    except subprocess.TimeoutExpired as stopped:
        output = (stopped.stdout or b"").decode() + (stopped.stderr or b"").decode() if isinstance(stopped.stdout, bytes) else (stopped.stdout or "") + (stopped.stderr or "")
        finished = False
    seconds = time.perf_counter() - t0
    found = PROGRESS.findall(output)
    if not found:
        raise RuntimeError(f"{name}: no mutmut progress in its output:\n{output[-3000:]}")
    done, total, killed, no_tests, timeout, suspicious, survived, skipped = map(int, found[-1])
    results = subprocess.run([mutmut, "results"], cwd=folder, env=env, capture_output=True, text=True).stdout
    survivors = [line.split(":")[0].strip() for line in results.splitlines() if line.strip().endswith("survived")]
    diffs = {m: subprocess.run([mutmut, "show", m], cwd=folder, env=env, capture_output=True, text=True).stdout for m in survivors}
    shutil.rmtree(folder, ignore_errors=True)
    tested = done - no_tests - skipped
    return {
        "module": module, "tests": tests, "finished": finished, "seconds": round(seconds, 1),
        "mutants": total, "run": done, "killed": killed + timeout, "survived": survived, "suspicious": suspicious,
        "no_tests": no_tests, "skipped": skipped,
        "score": (killed + timeout) / tested if tested else None, "survivors": diffs,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", nargs="+", choices=sorted(TARGETS), default=list(TARGETS))
    parser.add_argument("--limit", type=float, default=1500.0, help="seconds per module before it is stopped")
    parser.add_argument("--children", type=int, default=2, help="mutants tested at once")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "mutation.json"))
    args = parser.parse_args()
    rows = {}
    for name in args.targets:
        rows[name] = run_target(name, args.limit, args.children)
        r = rows[name]
        print(f"{name}: {r['killed']}/{r['run'] - r['no_tests'] - r['skipped']} killed ({r['score']:.1%}), "
              f"{r['survived']} survived, {r['run']}/{r['mutants']} run in {r['seconds']:.0f} s", flush=True)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    write_json(args.out, {"commit": commit, "targets": rows})
    print("\n| module | mutants run | killed | survived | score |\n| --- | --- | --- | --- | --- |")
    for r in rows.values():
        print(f"| `{r['module']}` | {r['run']}/{r['mutants']}{'' if r['finished'] else ' (stopped)'} | {r['killed']} | {r['survived']} | {r['score']:.1%} |")


if __name__ == "__main__":
    main()
