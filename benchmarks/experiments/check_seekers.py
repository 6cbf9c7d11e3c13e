"""Seekers written for the check only, and the blind-spot sweep of every scripted seeker team.

The emergence benchmark asks whether trained hiders hold against seekers they have never met.
:class:`LineOfSightSeekers` is such a team: it is in no training recipe and no opponent pool, and
the env's players registry does not list it. Each seeker knows where every hider is (from the
env's public state, as every scripted team does). Its goal is the cell nearest to it, by the shortest
way round walls and boxes as they stand (:class:`policies.hide_and_seek.box_paths.BoxPaths`), from
which some hider can be seen, with no wall or box in the line. It goes there facing that hider.
So it sees over a plank where the raiders press on it, and looks through the door from outside
instead of walking in.

:func:`sweep` is the check of the yardsticks themselves. One still hider stands at every pose of a
grid over the whole map: each free cell's centre, and four points 0.3 m towards its corners. The
map has no boxes, and the hider stays idle for the episode. A seeker team that fails to see the
hider at some pose during play has a blind spot there; the hider could win by standing still.

    python benchmarks/experiments/check_seekers.py        # the sweep on hide_and_seek_v2: table, JSON, picture

It writes ``benchmarks/results/emergence_v2/blind_spots.json`` and ``blind_spots.png`` (each team's
unseen poses on the map).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]  # the repository (this file: benchmarks/<group>/<name>.py)
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from marl.floorplan import cell_centre  # noqa: E402
from marl.geometry import line_of_sight, rectangle_edges  # noqa: E402
from marl.progress import tqdm  # noqa: E402
from policies.hide_and_seek.scripted import RaidingAroundBoxes  # noqa: E402


class LineOfSightSeekers(RaidingAroundBoxes):
    """Seekers that walk to the nearest cell that sees a hider (see the module docstring); for the check only."""

    def _action(self, agent, i):
        env, paths = self.env, self._paths
        positions = env.agent_positions
        distances, predecessors = paths.search(self._free, positions[i])
        reachable = np.flatnonzero(np.isfinite(distances))
        best = None  # (path length, cell, hider)
        edges = rectangle_edges(env.box_positions, env.box_angles, env.box_half_extents) if len(env.box_positions) else (None, None)
        for h in self.hiders():
            targets = np.repeat(positions[h][None, :], len(reachable), axis=0)
            seen = line_of_sight(paths.centres[reachable], targets, env.arena.static_boxes, *edges)
            if seen.any():
                cells = reachable[seen]
                cell = int(cells[np.argmin(distances[cells])])
                if best is None or distances[cell] < best[0]:
                    best = (distances[cell], cell, h)
        if best is None:  # no cell sees any hider: raid round the boxes as the raiders do
            return super()._action(agent, i)
        _, cell, h = best
        return self.action(i, move_to=paths.aim(predecessors, cell), face=positions[h])


def seeker_teams() -> dict:
    """Every scripted seeker team of the env's registry, and the check-only team."""
    from envs import hide_and_seek_v2
    from policies.registry import opponents

    players = opponents(hide_and_seek_v2.parallel_env())
    return {**{name: p for name, p in players.items() if p.team == "seeker"}, "line-of-sight (check only)": LineOfSightSeekers}


def poses(plan) -> np.ndarray:
    """The sweep's hider poses: each free cell's centre and four points 0.3 m towards its corners."""
    points = []
    for cell in plan.free_cells:
        x, y = cell_centre(cell)
        points += [(x, y)] + [(x + dx, y + dy) for dx in (-0.3, 0.3) for dy in (-0.3, 0.3)]
    return np.array(points)


def sweep(env_kwargs: dict | None = None, teams: dict | None = None, seed: int = 7) -> dict:
    """Per seeker team: the poses (of :func:`poses`) where a still hider was never seen in play."""
    from envs import hide_and_seek_v2
    from envs.hide_and_seek.actions import IDLE

    env = hide_and_seek_v2.parallel_env(n_hiders=1, n_boxes=0, **(env_kwargs or {}))
    teams = seeker_teams() if teams is None else teams
    points = poses(env.config.plan)
    result = {}
    for name, team in teams.items():
        player = team(env)
        unseen, tried = [], 0
        for k, point in enumerate(tqdm(points, desc=f"sweep: {name}", unit="pose", leave=False)):
            try:
                observations, _ = env.reset(seed=seed + k, options={"agent_positions": {"hider_0": point}})
            except ValueError:
                continue  # the pose overlaps a wall
            tried += 1
            seen = False
            while env.agents:
                actions = player.act({a: None for a in env.agents if a.startswith("seeker")})
                actions["hider_0"] = np.asarray(IDLE, dtype=np.int64)
                _, _, _, _, infos = env.step(actions)
                seen |= bool(infos["hider_0"]["hider_seen"]) and not infos["hider_0"]["preparation"]
            if not seen:
                unseen.append([float(point[0]), float(point[1])])
        result[name] = {"poses": tried, "unseen": unseen}
    return result


def plot(path: Path, result: dict, env) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frame = env.render()
    fig, axes = plt.subplots(1, len(result), figsize=(3.2 * len(result), 3.6))
    scale = frame.shape[1] / env.config.plan.width
    for ax, (name, entry) in zip(np.atleast_1d(axes), result.items()):
        ax.imshow(frame)
        if entry["unseen"]:
            xy = np.array(entry["unseen"]) * scale
            ax.scatter(xy[:, 0], xy[:, 1], s=14, c="#cc0000", marker="x")
        ax.set_title(f"{name}\n{len(entry['unseen'])} of {entry['poses']} poses unseen", fontsize=8)
        ax.axis("off")
    fig.suptitle("Blind spots: a still hider never seen in play (red x), hide_and_seek_v2, no boxes", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    from envs import hide_and_seek_v2
    from marl.files import write_json

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "emergence_v2"), help="folder for blind_spots.json / .png")
    args = parser.parse_args(argv)
    result = sweep()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "blind_spots.json", {"env": "hide_and_seek_v2", "env_kwargs": {"n_hiders": 1, "n_boxes": 0}, "teams": result})
    env = hide_and_seek_v2.parallel_env(n_hiders=1, n_boxes=0, render_mode="rgb_array")
    env.reset(seed=0)
    plot(out / "blind_spots.png", result, env)
    print("| seeker team | poses | unseen |\n|---|---|---|")
    for name, entry in result.items():
        print(f"| {name} | {entry['poses']} | {len(entry['unseen'])} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
