"""Mutation testing of the core modules with mutmut (a benchmark: not run by CI).

For each target, a scratch copy of the repository is kept in ``--workdir`` and ``mutmut run``
mutates the module (operators, constants, comparisons, arguments, returns) and runs the tests
that cover each mutant; a mutant is *killed* when a test fails (or runs past mutmut's time
limit). mutmut keeps every verdict in the scratch copy, so a run that is stopped (``--limit``,
a cut-off) goes on where it stopped when started again (``--no-sync`` keeps the first pass's
code and tests: mutmut would otherwise throw away every verdict of a function whose test file
changed).

New tests meet the survivors through ``--retest-with``: the given test files run against every
survivor, forked per mutant as mutmut does (tests that fail on the unmutated code, i.e. a bug
fixed since the mutants were made, are left out); the verdicts are kept beside the scratch copy.

Survivors are sorted by hand: an *equivalent* mutant behaves exactly like the original (no
test can tell them apart); its name and the reason are listed in
``benchmarks/tools/mutation_equivalent.json``. A *test gap* is a survivor a test could catch but
none does yet; it is listed with the reason (what it changes, why no test pins it) in
``benchmarks/tools/mutation_gaps.json``. A survivor *killed by hand* is one a test fails on when the
mutant is applied to the current code by hand, where no retest can count it (the test pins a bug
fixed after the scratch copy was made, so it fails on the copy's code and is left out; or mutmut's
trampoline hides what it checks: a warning's caller line, a default in a signature); the test
and the reason are listed in ``benchmarks/tools/mutation_killed_by_hand.json``. Every other
survivor, and every mutant that no test runs, is *missed* and *unsorted*. The score is
(killed + killed by hand) / (mutants run - equivalent): a test gap counts as missed.

    pip install mutmut   # (3.x; not a dependency of the package)
    python benchmarks/tools/mutation.py [--targets mdp warehouse hide_and_seek motion] [--limit 3600]
    python benchmarks/tools/mutation.py --targets mdp --no-sync --limit 1200     # go on where it stopped
    python benchmarks/tools/mutation.py --targets mdp --retest-with tests/test_mdp_model.py
    python benchmarks/tools/mutation.py --report-only      # the table again from the scratch copies

Progress goes to ``<workdir>/<target>.log``. Prints a table and writes
``benchmarks/results/mutation.json`` (every survivor's diff, its verdict and, if equivalent,
the reason; the first pass's survivors and those the new tests killed).
"""

from __future__ import annotations

import argparse
import fnmatch
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the repository (this file: benchmarks/<group>/<name>.py)
sys.path.insert(0, str(ROOT))

from marl.files import write_json  # noqa: E402

#: Tests that start worker processes (tests/test_ppo_worker_pool.py, tests/test_sb3_workers_start.py) fail in
#: the forked child mutmut tests a mutant in, so every mutant would read as killed: they are in no list
#: here and meet the survivors through ``--retest-with ... --fresh`` (a fresh interpreter per mutant).
#: target -> (the module or package mutated, the tests run against it[, files not mutated]). The tests are those that
#: exercise the module in seconds: a surviving mutant runs every test that covers its function, so
#: test_warehouse_mdp.py (2 minutes of simulator sampling) and the MDP's four slowest tests (a PPO/IQL
#: training, the planner against every other policy, a simulated delivery rate: 2-10 s each) are left
#: out. marl/mdp/kernels.py is not mutated: mutmut's trampolines cannot be compiled by numba.
TARGETS = {
    "mdp": ("marl/mdp", [
        "tests/test_mdp.py", "tests/test_mdp_float.py", "tests/test_mdp_toolkit.py", "tests/test_mdp_total.py",
        "tests/test_mdp_average_warehouse.py", "tests/test_gridworld.py", "tests/test_grid_kernels.py",
        "tests/test_planner.py", "tests/test_mdp_average.py", "tests/test_mdp_evaluation.py", "tests/test_mdp_examples.py",
        "tests/test_mdp_finite_horizon.py", "tests/test_mdp_model.py", "tests/test_mdp_modified_policy_iteration.py",
        "tests/test_discounted_solver_cases.py", "tests/test_linear_programming_cases.py", "tests/test_iterative_evaluation_stopping.py",
        "tests/test_mdp_load_bad_meta.py", "tests/test_random_mdp_arguments.py", "tests/test_end_component_evaluate_bounds.py",
        "tests/test_total_reward_refusals.py", "tests/test_mdp_contraction_and_graph.py",
        "tests/test_warehouse_mdp.py::test_the_upper_reference_of_a_fleet_is_robots_times_one_robot",
        "tests/test_iql.py::test_a_resumed_iql_run_does_not_replay_the_first_seeds",
        "tests/test_iql.py::test_each_exploration_strategy_does_what_it_says",
        "--deselect", "tests/test_planner.py::test_no_other_policy_beats_it",
        "--deselect", "tests/test_mdp_average_warehouse.py::test_simulated_delivery_rate_matches_the_gain",
        # (its stacklevel check sees mutmut's trampoline frame, so it fails on every mutant and the clean run)
        "--deselect", "tests/test_mdp_average.py::test_relative_value_iteration_warns_at_the_callers_line",
    ], ["marl/mdp/kernels.py"]),
    "warehouse": ("envs/warehouse/warehouse.py", [
        "tests/test_env_contract.py", "tests/test_warehouse_dynamics.py", "tests/test_warehouse_errors.py",
        "tests/test_warehouse_inputs.py", "tests/test_warehouse_observations.py", "tests/test_warehouse_invariants.py",
        "tests/test_warehouse_physics_limits.py", "tests/test_warehouse_stations.py", "tests/test_warehouse_kernels.py",
        "tests/test_warehouse_batch.py", "tests/test_frame_legend.py", "tests/test_render.py",
    ]),
    # The warehouse's step itself (the parallel env is a fleet of one) and the physics of many arenas.
    "fleet": ("envs/warehouse/fleet.py", [
        "tests/test_env_contract.py", "tests/test_warehouse_dynamics.py", "tests/test_warehouse_kernels.py",
        "tests/test_warehouse_batch.py", "tests/test_warehouse_invariants.py", "tests/test_trajectory_digests.py",
        "tests/test_chipmunk_helper.py", "tests/test_vector_env.py", "tests/test_fleet_paths.py",
        "tests/test_warehouse_fleet_cases.py",
    ]),
    "batch_physics": ("marl/batch_physics.py", [
        "tests/test_batch_physics.py", "tests/test_chipmunk_helper.py", "tests/test_trajectory_digests.py", "tests/test_env_contract.py", "tests/test_vector_env.py",
        "tests/test_batch_physics_pins.py",
    ]),
    # The core's ray casts and lines of sight (the numpy reference the compiled kernels are checked against).
    "sensing": ("marl/sensing.py", [
        "tests/test_sensing_kernel.py", "tests/test_arena.py", "tests/test_grid_kernels.py", "tests/test_sensing_numpy_cases.py",
    ]),
    "geometry": ("marl/geometry.py", [
        "tests/test_geometry.py", "tests/test_hide_and_seek_geometry.py", "tests/test_arena.py", "tests/test_sensing_kernel.py",
        "tests/test_grid_kernels.py", "tests/test_geometry_hand_cases.py",
    ]),
    "ppo": ("policies/ppo.py", ["tests/test_ppo.py", "tests/test_ppo_mismatch.py", "tests/test_ppo_config.py",
                                 "tests/test_lean_policy.py", "tests/test_ppo_learner.py", "tests/test_ppo_model.py"]),
    "sb3_adapter": ("policies/sb3_vec_env.py", ["tests/test_sb3_vec_env.py", "tests/test_sb3_vec_env_plumbing.py",
                                            "tests/test_opponent_pool.py"]),
    "hide_and_seek": ("envs/hide_and_seek/hide_and_seek.py", [
        "tests/test_env_contract.py", "tests/test_hide_and_seek_errors.py", "tests/test_hide_and_seek_observations.py",
        "tests/test_hide_and_seek_invariants.py", "tests/test_hide_and_seek_physics.py", "tests/test_hide_and_seek_vision.py",
        "tests/test_hide_and_seek_geometry.py", "tests/test_hide_and_seek_render.py", "tests/test_hide_and_seek_v1.py",
        "tests/test_sensing_kernel.py", "tests/test_hide_and_seek_options.py",
    ]),
    # Hide-and-seek's step itself (the parallel env is a batch of one) and its grab / lock rules.
    "hide_and_seek_arenas": ("envs/hide_and_seek/arenas.py", [
        "tests/test_hide_and_seek_arenas.py", "tests/test_trajectory_digests.py", "tests/test_vector_env.py",
        "tests/test_env_contract.py", "tests/test_hide_and_seek_physics.py", "tests/test_hide_and_seek_v1.py",
        "tests/test_hide_and_seek_observations.py", "tests/test_hide_and_seek_batch_phases.py",
    ]),
    "hide_and_seek_tools": ("envs/hide_and_seek/tools.py", [
        "tests/test_hide_and_seek_arenas.py", "tests/test_hide_and_seek_lock_rule.py", "tests/test_hide_and_seek_physics.py",
        "tests/test_hide_and_seek_weld.py", "tests/test_vector_env.py", "tests/test_trajectory_digests.py",
        "tests/test_hide_and_seek_tool_rules.py",
    ]),
    # The warehouse's finite MDP (the single robot's states, the slip, the shaping potential). The simulator
    # check (17 s of sampling in its fixture) is left out: a mutant would pay it every time.
    "warehouse_mdp": ("envs/warehouse/mdp.py", [
        "tests/test_warehouse_mdp.py", "tests/test_mdp_average_warehouse.py", "tests/test_warehouse_batch.py",
        "tests/test_warehouse_mdp_cases.py",
        "--deselect", "tests/test_warehouse_mdp.py::test_simulator_transitions_match_the_mdp",
        "--deselect", "tests/test_mdp_average_warehouse.py::test_simulated_delivery_rate_matches_the_gain",
    ]),
    # What each hide-and-seek agent sees (the numpy reference of the compiled observation kernel).
    "hide_and_seek_observations": ("envs/hide_and_seek/observations.py", [
        "tests/test_hide_and_seek_observations.py", "tests/test_hide_and_seek_vision.py", "tests/test_env_contract.py",
        "tests/test_trajectory_digests.py", "tests/test_hide_and_seek_v1.py", "tests/test_hide_and_seek_arenas.py",
        "tests/test_hide_and_seek_physics.py", "tests/test_vector_env.py", "tests/test_selfplay.py",
        "tests/test_hide_and_seek_observation_fields.py",
    ]),
    "vector": ("envs/vector.py", [
        "tests/test_vector_env.py", "tests/test_env_contract.py", "tests/test_sb3_vec_env.py",
    ]),
    "iql": ("policies/iql.py", ["tests/test_iql.py", "tests/test_iql_learner.py"]),
    "reservations": ("policies/warehouse/cooperative_astar.py", ["tests/test_fleet_planner.py", "tests/test_reservations_cases.py"]),
    "mdp_structure": ("marl/mdp/structure.py", [
        "tests/test_mdp_total.py", "tests/test_mdp.py", "tests/test_mdp_float.py", "tests/test_gridworld.py",
        "tests/test_mdp_evaluation.py", "tests/test_mdp_toolkit.py",
    ]),
    "mdp_finite_horizon": ("marl/mdp/finite_horizon.py", ["tests/test_mdp_finite_horizon.py", "tests/test_mdp_toolkit.py"]),
    "mdp_average": ("marl/mdp/average.py", ["tests/test_mdp_average.py", "tests/test_mdp_average_warehouse.py",
                                            "--deselect", "tests/test_mdp_average_warehouse.py::test_simulated_delivery_rate_matches_the_gain"]),
    "motion": ("marl/motion.py", [
        "tests/test_motion.py", "tests/test_warehouse_dynamics.py", "tests/test_gridworld.py",
    ]),
}

EQUIVALENT_FILE = Path(__file__).resolve().with_name("mutation_equivalent.json")
GAPS_FILE = Path(__file__).resolve().with_name("mutation_gaps.json")
BY_HAND_FILE = Path(__file__).resolve().with_name("mutation_killed_by_hand.json")
#: mutmut's progress line: done/total, then killed, no tests, timeout, suspicious, survived, skipped.
PROGRESS = re.compile(r"(\d+)/(\d+)\s+🎉 (\d+) 🫥 (\d+)\s+⏰ (\d+)\s+🤔 (\d+)\s+🙁 (\d+)\s+🔇 (\d+)")
KILLED = {"killed", "timeout", "segfault", "caught by type check", "killed by the new tests"}  # segfault: the CPU limit's SIGKILL


def sync_copy(folder: Path) -> None:
    """Bring the scratch copy up to date with the tree (tracked and new files), touching only what changed,
    so mutmut's cached verdicts for unchanged code stay valid."""
    listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                            capture_output=True, text=True, check=True).stdout.split("\n")
    for name in filter(None, listed):
        source = ROOT / name
        if name.endswith((".png", ".gif")) or not source.is_file():
            continue
        target = folder / name
        if target.is_file() and target.read_bytes() == source.read_bytes():
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, target)


def run_mutmut(name: str, folder: Path, limit: float, children: int, only: list[str] | None = None) -> bool:
    """``mutmut run`` in the scratch copy, its output appended to ``<workdir>/<name>.log``; True if it finished.
    ``only``: mutant names or fnmatch patterns to (re)run, nothing else."""
    module, tests, *skip = TARGETS[name]
    (folder / "setup.cfg").write_text(
        "[mutmut]\nsource_paths = " + module + "\npytest_add_cli_args_test_selection = " + "\n    ".join(tests)
        + "\nalso_copy = envs\n    policies\n    marl\n    benchmarks\n"
        + ("do_not_mutate = " + "\n    ".join(skip[0]) + "\n" if skip else "")
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # the mutants, not this tree
    mutmut = str(Path(sys.executable).with_name("mutmut"))
    with open(folder.parent / f"{name}.log", "a") as log:
        log.write(f"\n=== {time.strftime('%Y-%m-%d %H:%M:%S')} mutmut run --max-children {children} ===\n")
        log.flush()
        proc = subprocess.Popen([mutmut, "run", "--max-children", str(children), *(only or [])], cwd=folder, env=env,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            proc.wait(timeout=limit)
            return proc.returncode == 0
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGINT)  # mutmut stops its workers and keeps the verdicts so far
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            return False


#: Runs in ``<scratch>/mutants``: the given test files against each listed mutant, forked after one import as
#: mutmut does (MUTANT_UNDER_TEST selects the mutant). Tests that fail on the unmutated code (a bug fixed
#: since the mutants were made) are left out. Prints "killed NAME" / "survived NAME" as it goes.
RETEST_SCRIPT = r"""
import json, os, shutil, sys
sys.path.insert(0, os.getcwd())
import pytest
from mutmut.mutation import trampoline
from tqdm import std as tqdm_std
files, names = json.loads(sys.argv[1]), json.loads(sys.stdin.read())
local = []
for f in files:
    dst = os.path.join("tests", "_retest_" + os.path.basename(f))
    shutil.copy(f, dst)
    local.append(dst)
class Failures:
    def __init__(self):
        self.ids = []
    def pytest_runtest_logreport(self, report):
        if report.failed:
            self.ids.append(report.nodeid)
def run(name, extra):
    if os.environ.get("RETEST_FRESH"):  # a fresh interpreter per mutant: for tests that start worker processes
        import subprocess
        env = dict(os.environ, MUTANT_UNDER_TEST=name)
        return subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *extra, *local],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode
    pid = os.fork()
    if pid == 0:
        # A lock of tqdm's own: its multiprocessing lock is a semaphore shared across fork, and a mutant that
        # raises inside a bar's refresh leaves it held, so every later child would wait on it for good.
        if hasattr(tqdm_std.TqdmDefaultWriteLock, "mp_lock"):
            del tqdm_std.TqdmDefaultWriteLock.mp_lock
        tqdm_std.tqdm.set_lock(tqdm_std.TqdmDefaultWriteLock())
        os.environ["MUTANT_UNDER_TEST"] = name
        trampoline._mutant_under_test = name
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1); os.dup2(null, 2)
        os._exit(int(pytest.main(["-x", "-q", "-p", "no:cacheprovider", *extra, *local])))
    return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
failures = Failures()
pytest.main(["-q", "-p", "no:cacheprovider", *local], plugins=[failures])
deselect = [x for nodeid in failures.ids for x in ("--deselect", nodeid)]
print("baseline-failures " + json.dumps(failures.ids), flush=True)
for name in names:
    code = run(name, deselect)
    print(("survived " if code in (0, 5) else "killed ") + name, flush=True)
for f in local:
    os.remove(f)
"""


def retest(name: str, folder: Path, tests: list[str], limit: float, only: list[str] | None = None,
           fresh: bool = False) -> bool:
    """Run ``tests`` (this tree's files) against every open survivor of the scratch copy not retested yet
    (``only``: those matching these names or fnmatch patterns; ``fresh``: each in a fresh interpreter, not a
    fork); the verdicts go to ``<workdir>/<name>.retest.json``. True if every survivor got its verdict."""
    record = folder.parent / f"{name}.retest.json"
    digest = hashlib.sha256(b"".join((ROOT / t).read_bytes() for t in tests)).hexdigest()
    done = json.loads(record.read_text()) if record.exists() else {"tests": tests, "verdicts": {}, "tests_sha256": digest}
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if fresh:
        env["RETEST_FRESH"] = "1"  # read by RETEST_SCRIPT
    mutmut = str(Path(sys.executable).with_name("mutmut"))
    listing = subprocess.run([mutmut, "results"], cwd=folder, env=env, capture_output=True, text=True, check=True).stdout
    todo = [line.strip().rsplit(": ", 1)[0] for line in listing.splitlines()
            if line.strip().endswith((": survived", ": no tests", ": suspicious"))]
    # (a record without a digest is from before it was kept: its survivors are tried again too)
    if done.get("tests_sha256") != digest:  # the tests changed: what survived them before is tried again
        done["verdicts"] = {m: v for m, v in done["verdicts"].items() if v == "killed"}
        done["tests_sha256"], done["tests"] = digest, tests
    todo = [m for m in todo if m not in done["verdicts"] and (not only or any(fnmatch.fnmatchcase(m, p) for p in only))]
    proc = subprocess.Popen([sys.executable, "-c", RETEST_SCRIPT, json.dumps([str(ROOT / t) for t in tests])],
                            cwd=folder / "mutants", env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    proc.stdin.write(json.dumps(todo))
    proc.stdin.close()
    t0, finished = time.perf_counter(), True
    with open(folder.parent / f"{name}.log", "a") as log:
        log.write(f"\n=== {time.strftime('%Y-%m-%d %H:%M:%S')} retest of {len(todo)} survivors with {tests} ===\n")
        for line in proc.stdout:
            log.write(line)
            log.flush()
            verdict, _, mutant = line.strip().partition(" ")
            if verdict == "baseline-failures":
                done["left_out_failing_on_the_unmutated_code"] = json.loads(mutant)
            elif verdict in ("killed", "survived"):
                done["verdicts"][mutant] = verdict
                if len(done["verdicts"]) % 10 == 0:
                    record.write_text(json.dumps(done, indent=1, ensure_ascii=False))
            if time.perf_counter() - t0 > limit:
                os.killpg(proc.pid, signal.SIGKILL)
                finished = False
                break
    proc.wait()
    record.write_text(json.dumps(done, indent=1, ensure_ascii=False))
    return finished


def collect(name: str, folder: Path, equivalent: dict[str, str], gaps: dict[str, str], by_hand: dict[str, str],
            finished: bool, seconds: float) -> dict:
    """Every mutant's verdict from the scratch copy, the survivors' diffs, and the counts."""
    module, tests, *skip = TARGETS[name]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    mutmut = str(Path(sys.executable).with_name("mutmut"))
    listing = subprocess.run([mutmut, "results", "--all", "true"], cwd=folder, env=env, capture_output=True,
                             text=True, check=True).stdout
    status = dict(line.strip().rsplit(": ", 1) for line in listing.splitlines() if ": " in line)
    record = folder.parent / f"{name}.retest.json"
    retested = json.loads(record.read_text()) if record.exists() else {"verdicts": {}}
    killed_by_new_tests = sorted(m for m, v in retested["verdicts"].items() if v == "killed" and m in status
                                 and status[m] in ("survived", "no tests", "suspicious"))
    for m in killed_by_new_tests:
        status[m] = "killed by the new tests"
    open_ = sorted(m for m, s in status.items() if s in ("survived", "no tests", "suspicious"))
    script = ("import json, sys\nfrom mutmut.mutation.diff_apply import get_diff_for_mutant\n"
              "print(json.dumps({m: get_diff_for_mutant(m) for m in json.load(sys.stdin)}))")
    diffs = json.loads(subprocess.run([sys.executable, "-c", script], cwd=folder, env=env, input=json.dumps(open_),
                                      capture_output=True, text=True, check=True).stdout) if open_ else {}
    survivors = {}
    for m in open_:
        entry = {"status": status[m], "diff": diffs[m]}
        survivors[m] = {"status": status[m], "diff": diffs[m]}
    counts = {s: sum(1 for v in status.values() if v == s) for s in sorted(set(status.values()))}
    not_run = sum(1 for s in status.values() if s in ("not checked", "check was interrupted by user"))
    row = {
        "module": module, "tests": tests, "finished": finished and not_run == 0, "seconds": round(seconds, 1),
        "mutants": len(status), "run": len(status) - not_run, "killed": sum(n for s, n in counts.items() if s in KILLED),
        "not_run": not_run, "by_status": counts, "survivors": survivors, "killed_by_new_tests": killed_by_new_tests,
        "retest": {k: v for k, v in retested.items() if k != "verdicts"} | {"retested": len(retested["verdicts"])},
    }
    row["equivalent_but_killed"] = sorted(m for m in equivalent if m.startswith(prefix(module)) and status.get(m) in KILLED)
    return sort_survivors(row, equivalent, gaps, by_hand)


def sort_survivors(row: dict, equivalent: dict[str, str], gaps: dict[str, str], by_hand: dict[str, str]) -> dict:
    """Each survivor's verdict from the hand-sorted lists (equivalent, killed by hand, test gap, else unsorted)
    and the counts that follow. Works on a stored row too, so a target whose scratch copy is gone can be sorted
    again."""
    for m, entry in row["survivors"].items():
        entry.pop("reason", None)
        if entry["status"] in ("survived", "no tests") and m in equivalent:  # (equivalent whether a test runs it or not)
            entry.update(verdict="equivalent", reason=equivalent[m])
        elif m in by_hand:
            entry.update(verdict="killed by hand", reason=by_hand[m])
        elif m in gaps:
            entry.update(verdict="test gap", reason=gaps[m])
        else:
            entry["verdict"] = "missed"
    verdicts = [e["verdict"] for e in row["survivors"].values()]
    row["equivalent"] = verdicts.count("equivalent")
    row["killed_by_hand"] = verdicts.count("killed by hand")
    row["test_gaps"] = verdicts.count("test gap")
    row["unsorted"] = verdicts.count("missed")
    row["missed"] = row["test_gaps"] + row["unsorted"]
    judged = row["run"] - row["equivalent"]
    row["score"] = (row["killed"] + row["killed_by_hand"]) / judged if judged else None
    return row


def read_verdicts(path: Path) -> dict[str, str]:
    """A hand-sorted list (``{target: {mutant: reason}}``) as one ``{mutant: reason}``; {} if it is not there."""
    return {m: why for group in json.loads(path.read_text()).values() for m, why in group.items()} if path.exists() else {}


def prefix(module: str) -> str:
    """The start of the mutant names of a module or package (``marl/mdp`` -> ``marl.mdp.``)."""
    return module.removesuffix(".py").replace("/", ".") + "."


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", nargs="+", choices=sorted(TARGETS), default=list(TARGETS))
    parser.add_argument("--limit", type=float, default=3600.0, help="seconds per target before its run is stopped")
    parser.add_argument("--children", type=int, default=1, help="mutants tested at once")
    parser.add_argument("--workdir", default="/tmp/marl-mutation", help="scratch copies, kept between runs")
    parser.add_argument("--report-only", action="store_true", help="no mutmut run: the table from the scratch copies")
    parser.add_argument("--retest-with", nargs="+", metavar="TESTFILE", default=None,
                        help="no mutmut run: these test files (new tests) against every survivor so far")
    parser.add_argument("--fresh", action="store_true",
                        help="--retest-with in a fresh interpreter per mutant, not a fork (tests that start worker "
                             "processes fail in a forked child; slower)")
    parser.add_argument("--only", nargs="+", metavar="PATTERN", default=None,
                        help="mutmut runs (or --retest-with tries) only the mutants matching these names or fnmatch patterns")
    parser.add_argument("--no-sync", action="store_true",
                        help="resume on the scratch copy as it is (the first pass's code and tests)")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "mutation.json"))
    args = parser.parse_args()
    if not args.report_only:
        listed = [t.split("::")[0] for name in args.targets for t in TARGETS[name][1] if t.startswith("tests/")]
        gone = sorted({t for t in listed if not (ROOT / t).is_file()})
        if gone:  # a test file renamed or folded since TARGETS was written: mutmut would fail on it, mutant by mutant
            parser.error(f"TARGETS lists test files that are not there: {', '.join(gone)}")
    workdir = Path(args.workdir)
    equivalent, gaps, by_hand = (read_verdicts(f) for f in (EQUIVALENT_FILE, GAPS_FILE, BY_HAND_FILE))
    previous = json.loads(Path(args.out).read_text()).get("targets", {}) if Path(args.out).exists() else {}
    rows = {k: sort_survivors(v, equivalent, gaps, by_hand) for k, v in previous.items()
            if k in TARGETS and k not in args.targets and "equivalent" in v}
    for name in args.targets:
        folder = workdir / name
        if args.report_only and not (folder / "mutants").is_dir():  # its scratch copy is gone: the stored row, sorted again
            if "equivalent" in previous.get(name, {}):
                rows[name] = sort_survivors(previous[name], equivalent, gaps, by_hand)
            continue
        folder.mkdir(parents=True, exist_ok=True)
        t0, finished = time.perf_counter(), True
        if args.retest_with:
            finished = retest(name, folder, args.retest_with, args.limit, args.only, args.fresh) and previous.get(name, {}).get("finished", False)
        elif args.report_only:
            finished = previous.get(name, {}).get("finished", False)  # as the last run left it
        else:
            if not args.no_sync:
                sync_copy(folder)
            finished = run_mutmut(name, folder, args.limit, args.children, args.only)
        seconds = time.perf_counter() - t0 if not args.report_only else previous.get(name, {}).get("seconds", 0.0)
        if args.retest_with:
            seconds = 0.0  # mutmut's own time only (the retest's is in the log)
        r = rows[name] = collect(name, folder, equivalent, gaps, by_hand, finished, seconds)
        before = previous.get(name, {})
        # the first pass (the run before, unless one is kept already): its survivors, and those killed since
        was = before.get("first_pass") or ({"survivors": sorted(before["survivors"]), "run": before["run"]}
                                           if "equivalent" in before and not args.report_only else None)
        r["seconds_total"] = round(r["seconds"] + (before.get("seconds_total", before.get("seconds", 0.0))
                                                   if "equivalent" in before and not args.report_only else 0.0), 1) \
            if not args.report_only else before.get("seconds_total", r["seconds"])
        if was:
            r["first_pass"] = was
            r["killed_since_first_pass"] = sorted(m for m in was["survivors"] if m not in r["survivors"])
        print(f"{name}: {r['killed']} killed, {r['equivalent']} equivalent, {r['missed']} missed ({r['unsorted']} unsorted) of {r['run']}/"
              f"{r['mutants']} run ({'-' if r['score'] is None else format(r['score'], '.1%')}) in {r['seconds']:.0f} s",
              flush=True)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    write_json(args.out, {"commit": commit, "load_average": os.getloadavg(), "targets": rows})
    print("\n| module | mutants | killed | by hand | equivalent | test gaps | unsorted | score |\n"
          "| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows.values():
        run = f"{r['run']:,}" if r["finished"] else f"{r['run']:,} of {r['mutants']:,} (stopped)"
        score = "" if r["score"] is None else f"{r['score']:.1%}"
        print(f"| `{r['module']}` | {run} | {r['killed']:,} | {r['killed_by_hand']} | {r['equivalent']} | {r['test_gaps']} | {r['unsorted']} "
              f"| {score} |")


if __name__ == "__main__":
    main()
