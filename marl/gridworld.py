"""Textbook grid worlds from a small TOML spec, turned into :class:`marl.mdp.MDP`.

The spec (see ``DESIGN.md``)::

    name = "classic"                  # optional; default: the file's stem
    description = "..."               # optional, one line
    layout = ["...+", ".#.-", "...."] # '.' floor, '#' wall, plus the chars declared below
    living_reward = -0.04             # R(s) of every ordinary cell
    gamma = 1.0                       # discount in [0, 1]
    slip = 0.1                        # veer to EACH side with this probability, in [0, 0.5)
    [terminals]                       # cells where the episode ends, with their reward
    "+" = 1.0
    "-" = -1.0
    [rewards]                         # optional: ordinary (non-terminal) cells with their own R(s)
    "$" = 10.0

Reward-on-state convention (the course's): ``V(s) = R(s) + gamma * max_a sum_s' P V``.
A terminal's value is its reward and the episode ends there (its MDP rows are empty).
Actions are the four moves of :mod:`marl.motion` (north, south, west, east; no "stay"),
and the transitions are *its* transitions: intended move with ``1 - 2*slip``, each
perpendicular side with ``slip``, a blocked move (wall or edge) stays put.

States are the free (non-wall) cells in reading order; :meth:`GridWorld.grid` maps a
state vector back onto the layout. The course's example worlds ship with the package
(``marl/worlds/*.toml``); :func:`load` takes a path or one of their names.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from marl import motion
from marl.files import read_text
from marl.floorplan import FLOOR, WALL, Cell, FloorPlan, parse
from marl.mdp import MDP, SolveResult, end_components, policy_iteration, value_iteration

#: The grid worlds' actions: motion's four moves (its action 0, "stay", is not one of them).
ACTIONS: tuple[motion.Action, ...] = (motion.Action.NORTH, motion.Action.SOUTH, motion.Action.WEST, motion.Action.EAST)
ACTION_NAMES: tuple[str, ...] = tuple(a.name.lower() for a in ACTIONS)
ARROWS: dict[str, str] = {"north": "\u2191", "south": "\u2193", "west": "\u2190", "east": "\u2192"}
ASCII_ARROWS: dict[str, str] = {"north": "^", "south": "v", "west": "<", "east": ">"}

SPEC_KEYS = ("name", "description", "layout", "living_reward", "gamma", "slip", "terminals", "rewards")
REQUIRED_KEYS = ("layout", "living_reward", "gamma", "terminals")

_WORLDS_PACKAGE = "marl.worlds"


@dataclass(frozen=True, eq=False)
class GridWorld:
    """A validated grid-world spec. Build it with :func:`from_spec`, :func:`from_toml` or :func:`load`."""

    plan: FloorPlan
    living_reward: float
    gamma: float
    slip: float
    terminals: dict[str, float]
    rewards: dict[str, float] = field(default_factory=dict)
    name: str = "custom"
    description: str = ""

    # --- states ------------------------------------------------------------------------------

    @cached_property
    def cells(self) -> list[Cell]:
        """The states: every free cell, in reading order."""
        return list(self.plan.free_cells)

    @cached_property
    def index(self) -> dict[Cell, int]:
        return {cell: i for i, cell in enumerate(self.cells)}

    def is_terminal(self, cell: Cell) -> bool:
        return self.plan.char(cell) in self.terminals

    def reward(self, cell: Cell) -> float:
        """R(s) under the reward-on-state convention."""
        ch = self.plan.char(cell)
        if ch in self.terminals:
            return self.terminals[ch]
        return self.rewards.get(ch, self.living_reward)

    # --- the MDP ---------------------------------------------------------------------------

    @cached_property
    def mdp(self) -> MDP:
        """The MDP: S free cells x 4 moves, transitions from :func:`marl.motion.transition`."""
        S, A = len(self.cells), len(ACTIONS)
        rows, cols, probs = [], [], []
        terminal = np.zeros(S, dtype=bool)
        R = np.zeros((S, A))
        for s, cell in enumerate(self.cells):
            R[s] = self.reward(cell)
            if self.is_terminal(cell):
                terminal[s] = True  # the episode ends: empty rows
                continue
            for a, action in enumerate(ACTIONS):
                for nxt, p in motion.transition(self.plan, cell, action, self.slip).items():
                    rows.append(s * A + a)
                    cols.append(self.index[nxt])
                    probs.append(p)
        P = sp.csr_array((probs, (rows, cols)), shape=(S * A, S))
        return MDP(P, R, self.gamma, terminal, state_labels=list(self.cells), action_labels=list(ACTION_NAMES))

    def solve(self, method: str = "vi", tol: float = 1e-10) -> SolveResult:
        """Solve the world exactly: ``"vi"`` (value iteration to ``tol``) or ``"pi"`` (policy iteration)."""
        if method == "vi":
            return value_iteration(self.mdp, tol=tol)
        if method == "pi":
            return policy_iteration(self.mdp)
        raise ValueError(f"method: must be 'vi' (value iteration) or 'pi' (policy iteration), got {method!r}")

    def initial_values(self) -> np.ndarray:
        """The course's V_0: 0 on ordinary cells, a terminal's own reward on terminals."""
        return np.where(self.mdp.terminal, self.mdp.R[:, 0], 0.0)

    # --- back onto the layout -----------------------------------------------------------------

    def grid(self, values) -> list[list]:
        """A (height, width) nested list of ``values[state]``, with None on walls."""
        values = list(values)
        if len(values) != len(self.cells):
            raise ValueError(f"values: need one per state ({len(self.cells)}), got {len(values)}")
        table: list[list] = [[None] * self.plan.width for _ in range(self.plan.height)]
        for (r, c), v in zip(self.cells, values):
            table[r][c] = v
        return table

    def policy_grid(self, policy) -> list[list[str | None]]:
        """Action names per cell (``"north"`` ...), None on walls and terminals (no action there)."""
        names = [None if self.is_terminal(cell) else ACTION_NAMES[int(a)] for cell, a in zip(self.cells, policy)]
        return self.grid(names)

    def cell(self, state: int) -> Cell:
        return self.cells[state]


# --- building from specs --------------------------------------------------------------------------


def _number(spec: dict, key: str, where: str) -> float:
    value = spec[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where}{key}: must be a finite number, got {value!r}")
    return float(value)


def _char_table(spec: dict, key: str, where: str) -> dict[str, float]:
    table = spec.get(key, {})
    if not isinstance(table, dict):
        raise ValueError(f'{where}{key}: must be a table of cell character -> reward, e.g. [{key}] "+" = 1.0')
    out: dict[str, float] = {}
    for ch, value in table.items():
        if len(ch) != 1 or ch in (FLOOR, WALL) or ch.isspace():
            raise ValueError(f"{where}{key}: keys must be single characters other than '.', '#' and space, got {ch!r}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{where}{key}.{ch!r}: must be a finite number, got {value!r}")
        out[ch] = float(value)
    return out


def from_spec(spec: dict, name: str = "custom") -> GridWorld:
    """Validate a parsed spec (the TOML's dict) and build the world; errors name the key."""
    where = f"grid world {spec.get('name', name)!r}: "
    if not isinstance(spec, dict):
        raise ValueError(f"{where}the spec must be a table, got {type(spec).__name__}")
    unknown = sorted(set(spec) - set(SPEC_KEYS))
    if unknown:
        raise ValueError(f"{where}unknown keys {unknown}; allowed keys are {list(SPEC_KEYS)}")
    missing = [k for k in REQUIRED_KEYS if k not in spec]
    if missing:
        raise ValueError(f"{where}missing keys {missing}; a spec needs {list(REQUIRED_KEYS)} (slip defaults to {motion.DEFAULT_SLIP})")
    layout = spec["layout"]
    if not isinstance(layout, list) or not layout or not all(isinstance(row, str) for row in layout):
        raise ValueError(f'{where}layout: must be a non-empty list of row strings, e.g. ["...+", ".#.-"]')
    terminals = _char_table(spec, "terminals", where)
    rewards = _char_table(spec, "rewards", where)
    both = sorted(set(terminals) & set(rewards))
    if both:
        raise ValueError(f"{where}characters {both} are declared both as terminals and as rewards")
    allowed = {FLOOR, WALL} | set(terminals) | set(rewards)
    for r, row in enumerate(layout):
        for c, ch in enumerate(row.strip()):
            if ch not in allowed:
                raise ValueError(
                    f"{where}layout: unknown cell character {ch!r} at row {r}, column {c}; allowed are "
                    f"'.' (floor), '#' (wall) and the declared terminals/rewards {sorted(set(terminals) | set(rewards))}"
                )
    try:
        plan = parse(layout, name=str(spec.get("name", name)), extra_chars="".join(sorted(allowed)))
    except ValueError as error:
        raise ValueError(f"{where}{error}") from None
    present = set("".join(plan.rows))
    absent = sorted((set(terminals) | set(rewards)) - present)
    if absent:
        raise ValueError(f"{where}characters {absent} are declared but appear nowhere in the layout")
    living = _number(spec, "living_reward", where)
    gamma = _number(spec, "gamma", where)
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"{where}gamma: must lie in [0, 1], got {gamma}")
    try:
        slip = motion.check_slip(spec.get("slip", motion.DEFAULT_SLIP))
    except ValueError as error:
        raise ValueError(f"{where}{error}") from None
    world = GridWorld(
        plan=plan,
        living_reward=living,
        gamma=gamma,
        slip=slip,
        terminals=terminals,
        rewards=rewards,
        name=str(spec.get("name", name)),
        description=str(spec.get("description", "")),
    )
    if gamma == 1.0:
        try:  # an undiscounted world must be well posed: no cycle that earns, an exit (or a zero-reward cycle) everywhere
            end_components(world.mdp)
        except ValueError as error:
            raise ValueError(f"{where}{error}") from None
    return world


def from_toml(text: str, name: str = "custom") -> GridWorld:
    """Parse TOML text and build the world."""
    try:
        spec = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"grid world {name!r}: not valid TOML: {error}") from None
    return from_spec(spec, name=name)


def shipped_names() -> tuple[str, ...]:
    """Names of the example worlds shipped inside the package (``marl/worlds/*.toml``)."""
    folder = resources.files(_WORLDS_PACKAGE)
    return tuple(sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml")))


def shipped(name: str) -> GridWorld:
    """One of the shipped example worlds, by name."""
    names = shipped_names()
    if name not in names:
        raise ValueError(f"grid world: unknown world {name!r}; shipped worlds are {list(names)} (or give a path to a .toml file)")
    text = resources.files(_WORLDS_PACKAGE).joinpath(f"{name}.toml").read_text(encoding="utf-8")
    return from_toml(text, name=name)


def load(source: str | Path) -> GridWorld:
    """A world from a path to a TOML file, or the name of a shipped world."""
    path = Path(source)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ValueError(f"grid world: no such file {str(path)!r}; shipped worlds are {list(shipped_names())}")
        return from_toml(read_text(path, "grid world"), name=path.stem)
    return shipped(str(source))
