"""The Ray driver of ``marl train --backend rllib --address ...`` in a child process of its own.

Why: when the head of a Ray cluster goes away (its machine dies, its processes are ended),
Ray's C++ core in the driver ends the driver process at once (``_Exit(1)``, e.g. "The
connection to the plasma store is failed. Terminate the process."): no Python exception,
no ``finally``, no message on the terminal, only exit status 1 and a line in a log file on
the head. No code in that process can turn this into a clear error. So ``marl train``
starts the training (the Ray driver) in a spawned child and waits for it; when the child
ends without saying why and the head no longer answers, the parent raises one
``ValueError`` (the CLI prints it as one line, exit status 2) that says the cluster is
lost and where the last checkpoint is, which ``--resume`` continues (on a local Ray, or on
a cluster again with ``--address``).

The checkpoint is intact whenever the driver dies: every piece of it is written next to
the old one and swapped in by renames (:meth:`policies.rllib_backend.RLlibLearner._save_algorithm`,
:func:`marl.files.write_atomic`).

Only the parent's side runs here without Ray; the child imports Ray as usual.
"""

from __future__ import annotations

import multiprocessing
import signal
import sys
import threading
from pathlib import Path
from typing import Callable

from marl.runs import RunDir


def run_driver_in_child(work: Callable, args, address: str, out: Path) -> int:
    """Run ``work(args)`` (a module-level function: it is pickled by name) as the Ray driver in a
    spawned child process and return its exit status.

    A ``ValueError`` in the child (a wrong option, a head that does not answer at start) is
    raised again here, with its own message. A child that ends otherwise while the head at
    ``address`` no longer answers becomes the one-line "lost the Ray cluster" error.
    """
    context = multiprocessing.get_context("spawn")  # a fresh interpreter: no forked Ray or torch state
    receiver, sender = context.Pipe(duplex=False)
    child = context.Process(target=_child_main, args=(work, args, address, sender), name="marl-ray-driver")
    child.start()
    sender.close()
    restore = _pass_sigterm_to(child)
    try:
        child.join()
    except KeyboardInterrupt:  # the child got the same Ctrl-C: let it stop Ray and exit
        child.join(timeout=60)
        raise
    finally:
        restore()
    try:
        report = receiver.recv() if receiver.poll() else None
    except EOFError:  # the child ended without a word (Ray ended it, or a signal did)
        report = None
    receiver.close()
    if report is not None:
        kind, value = report
        if kind == "error":
            raise ValueError(value)
        return int(value)
    if child.exitcode == 0:
        return 0
    if not _answers(address):
        raise ValueError(_lost_cluster_message(address, out, args.env, child.exitcode))
    raise ValueError(
        f"--address: the Ray driver process ended unexpectedly (exit status {child.exitcode}) while the head at "
        f"{address!r} still answers; Ray's own logs are in the head's session folder (ray start --temp-dir, "
        "default /tmp/ray/session_latest/logs)"
    )


def _pass_sigterm_to(child) -> Callable[[], None]:
    """While the child runs, a SIGTERM to ``marl train`` ends the child too (not only the parent,
    which would leave the driver training on its own); returns the undo."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def end_both(number, frame):
        child.terminate()
        child.join(timeout=30)
        sys.exit(128 + number)

    previous = signal.signal(signal.SIGTERM, end_both)
    return lambda: signal.signal(signal.SIGTERM, previous)


def _child_main(work: Callable, args, address: str, sender) -> None:
    from tqdm import tqdm

    # tqdm's default lock is a multiprocessing semaphore, registered with the parent's resource
    # tracker: a child ended by Ray could not release it, and the parent would warn of a leak.
    tqdm.set_lock(threading.RLock())
    try:
        code = int(work(args) or 0)
    except ValueError as error:
        sender.send(("error", str(error)))
        sys.exit(2)
    except BaseException:
        if _answers(address):
            raise  # not the cluster: the traceback is the useful message
        sys.exit(1)  # the cluster is gone: the parent says so in one line
    sender.send(("done", code))
    sys.exit(code)


def _answers(address: str) -> bool:
    """Whether something still listens at HOST:PORT (True for address forms that cannot be probed)."""
    from policies.rllib_backend import _probe

    try:
        _probe(address, timeout=5.0)
    except ValueError:
        return False
    return True


def _lost_cluster_message(address: str, out: Path, env: str, exit_status: int | None) -> str:
    run = RunDir(Path(out))
    if run.checkpoint_progress.is_file():
        steps = int(run.read_progress()["agent_steps"])
        where = (
            f"the last checkpoint ({steps:,} agent-steps) is intact in {str(run.checkpoint_dir)!r}: continue it with "
            f"`marl train {env} --backend rllib --out {out} --resume` (a local Ray; add --address HOST:PORT for a cluster)"
        )
    else:
        where = f"no checkpoint was written yet in {str(run.checkpoint_dir)!r}: start the run again"
    return (
        f"--address: lost the Ray cluster at {address!r} during training: the head stopped answering and Ray ended "
        f"the driver (exit status {exit_status}); {where}"
    )
