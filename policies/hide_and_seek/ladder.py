"""A reverse curriculum gated on success: a ladder of starts moved back from the fort as the hiders hold each.

Each :class:`Rung` is a start of the game, set by the env's curriculum knobs
(:data:`envs.hide_and_seek.config.KNOB_RANGES`): the first has a plank just in front of the door and
a hider behind it (one push and a lock from a fort), each next one moves the plank further away, and
the last is the default game (every knob at 0). :class:`Ladder` keeps the hiders on one rung and
moves them only on their success, never on time:

- it **advances** when the hiders *hold* the rung: their hidden fraction, averaged over the last
  ``episodes`` episodes played on it, is at least ``advance`` against every group of seekers
  they have met (the learner's own seekers, the opponent pool's past seekers, and each scripted
  team apart: holding against one opponent's weakness is not holding, and a weak group must not
  hide a strong one's verdict in a mean), and, on a rung with a ``fort_gate``, their fort rate
  over its last ``episodes`` episodes (every group together) is at least that gate: a plank
  locked where it lay can block a lane and hide the hiders without being a fort;
- it **retreats** one rung when that average falls below ``retreat`` against any group (the
  hiders lost what the rung asks, e.g. after the seekers learnt to break it);
- an episode counts for the rung it was played on, so episodes begun before a move are left out.

Every move is an event (agent-steps, CPU seconds, from, to, the means that decided it) and the first
time each rung is held is kept (``held``): the ladder's measured rungs, which the emergence benchmark
writes into its run folder. :meth:`Ladder.state` / :meth:`Ladder.from_state` carry it across a resume,
and :meth:`Ladder.with_rungs` gives it the rungs of a recipe changed on resume.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from envs.hide_and_seek.config import KNOB_RANGES
from marl.validation import check_number

#: The group of an episode played against the learner's own seekers; the pool's episodes are grouped
#: by who played their seekers ("past", or a scripted team's name).
LEARNER_SEEKERS, POOL_SEEKERS = "learner", "pool"


@dataclass(frozen=True)
class Rung:
    """One start of the game: ``knobs`` (name, value) pairs; every curriculum knob not named is 0.
    ``fort_gate``: the fort rate the hiders must also reach to hold it (0: none)."""

    name: str
    knobs: tuple[tuple[str, float], ...] = ()
    fort_gate: float = 0.0

    def __post_init__(self) -> None:
        check_number(f"ladder rung {self.name!r} fort_gate", self.fort_gate, 0.0, 1.0)
        for knob, value in self.knobs:
            if knob not in KNOB_RANGES:
                raise ValueError(f"ladder rung {self.name!r}: unknown knob {knob!r}; allowed: {sorted(KNOB_RANGES)}")
            check_number(f"ladder rung {self.name!r} {knob}", value, *KNOB_RANGES[knob])

    def values(self) -> dict[str, float]:
        """Every curriculum knob's value on this rung."""
        return {**{knob: 0.0 for knob in KNOB_RANGES}, **{knob: float(value) for knob, value in self.knobs}}

    @classmethod
    def from_json(cls, entry) -> "Rung":
        """From ``[name, knobs]`` or ``[name, knobs, fort_gate]``."""
        name, knobs, *gate = entry
        return cls(str(name), tuple((str(k), float(v)) for k, v in knobs), *(float(g) for g in gate))

    def to_json(self) -> list:
        return [self.name, [list(pair) for pair in self.knobs]] + ([self.fort_gate] if self.fort_gate else [])


def _start(behind: float, distance: float, min_distance: float = 0.12, room: float = 1.0, bonus: float = 10.0, shaping: float = 30.0) -> tuple:
    door = (("box_at_door_probability", 1.0), ("box_door_distance", distance), ("box_door_min_distance", min(min_distance, distance)))
    rewards = (("fort_bonus", bonus), ("door_shaping", shaping))
    return (*door, ("hider_behind_box_probability", behind), ("hider_room_probability", room), *rewards)


#: The default ladder (hide_and_seek_v2, the quadrant): a plank one push from the door with a hider
#: behind it -> beside the door -> 1 m and 1.5 m from it -> anywhere in the room -> the default
#: game. The rungs before the last pay a fort bonus of 10 (a fifth of the 48 play steps' hidden
#: reward) at the end of preparation and a door shaping of 30 per metre the planks come closer to
#: covering the door (potential-based: pushing before locking pays; without it the first runs
#: learnt to lock a plank where it lay, a lock that then held it 0.5-1 m short of the door; at 5
#: per metre, about 5 of return against 45 for hiding, runs 4 and 7 stalled at 1-1.5 m; at 30 the
#: eighth run held the 1 m and 1.5 m rungs); the default game pays neither. ``box_door_min_distance`` 0.12 m: a plank never starts a lock
#: away from a fort (a plank started across the door taught exactly that lock-at-once habit).
#: The 1 m rung halves the step from 0.6 m to 1.5 m, where the fourth run stalled (random hiders:
#: 0.57 hidden at 1 m, 0.43 at 1.5 m, against the raiders round boxes).
#:
#: No rung is gated on forts (``fort_gate``, available): the fort test asks for the plank's
#: covering pose, while a plank locked where the first rungs start it (0.12-0.6 m off that pose)
#: already shuts the door to every seeker. Gated at 0.5, the fifth and sixth runs stood on the
#: first rung for 3M agent-steps each, hidden 0.98-1.0 against every group, forts falling from
#: 0.06 to 0.01 (bonus 10, then 30 with a fort worth 78 against 45 of return): the frames show
#: the plank locked at the door within four steps, a shelter the test does not count.
FORT_GATE = 0.0
DEFAULT_RUNGS = (
    Rung("at the door", _start(behind=1.0, distance=0.3), FORT_GATE),
    Rung("beside the door", _start(behind=1.0, distance=0.6), FORT_GATE),
    Rung("a metre from the door", _start(behind=0.75, distance=1.0), FORT_GATE),
    Rung("near the door", _start(behind=0.5, distance=1.5), FORT_GATE),
    Rung("in the room", (("hider_room_probability", 1.0), ("fort_bonus", 10.0), ("door_shaping", 30.0)), FORT_GATE),
    Rung("default game", ()),
)


class Ladder:
    """Which rung the curriculum arenas play, moved on the hiders' success (see the module docstring)."""

    def __init__(self, rungs=DEFAULT_RUNGS, advance: float = 0.7, retreat: float = 0.3, episodes: int = 150,
                 groups=None, position: int = 0):  # fmt: skip
        self.rungs = tuple(rungs)
        if not self.rungs:
            raise ValueError("rungs: the ladder needs at least one rung")
        names = [r.name for r in self.rungs]
        if len(set(names)) != len(names):  # held rungs are kept by name
            raise ValueError(f"rungs: every rung needs its own name, got {names}")
        check_number("advance", advance, 0.0, 1.0)
        check_number("retreat", retreat, 0.0, advance)
        check_number("episodes", episodes, 1, 10**6, integer=True)
        check_number("position", position, 0, len(self.rungs) - 1, integer=True)
        self.advance, self.retreat, self.episodes = float(advance), float(retreat), int(episodes)
        # None: every group met so far counts (a group joins with its first episode, and stays).
        self.groups = None if groups is None else tuple(groups)
        self.position = int(position)
        self.windows = {group: deque(maxlen=self.episodes) for group in (self.groups or ())}
        self.forts: deque = deque(maxlen=self.episodes)  # the rung's last episodes' forts, every group
        #: Per rung name, the first time it was held: agent-steps, CPU seconds, the means.
        self.held: dict[str, dict] = {}
        #: Every move: agent-steps, CPU seconds, from, to, why, the means.
        self.events: list[dict] = []

    @property
    def rung(self) -> Rung:
        return self.rungs[self.position]

    def knobs(self) -> dict[str, float]:
        """The current rung's knob values (every curriculum knob)."""
        return self.rung.values()

    def means(self) -> dict[str, float | None]:
        """Per group, the mean hidden fraction of its window (None until the window is full)."""
        return {g: (float(np.mean(w)) if len(w) == self.episodes else None) for g, w in self.windows.items()}

    def fort_rate(self) -> float | None:
        """The mean fort of the rung's last ``episodes`` episodes (None until there are that many)."""
        return float(np.mean(self.forts)) if len(self.forts) == self.episodes else None

    def observe(self, rung: int, group: str, hidden: float, agent_steps: int, cpu_seconds: float,
                fort: float = 0.0) -> str | None:  # fmt: skip
        """Count an episode played on rung ``rung`` against seekers of ``group`` (its hidden fraction,
        whether a fort stood at the end of preparation); returns ``"advance"`` / ``"retreat"`` when it
        moved the ladder, else None."""
        if rung != self.position or (self.groups is not None and group not in self.groups):
            return None
        self.windows.setdefault(group, deque(maxlen=self.episodes)).append(float(hidden))
        self.forts.append(float(fort))
        means = self.means()
        if any(m is not None and m < self.retreat for m in means.values()) and self.position > 0:
            return self._move(-1, "retreat", means, agent_steps, cpu_seconds)
        forts_held = not self.rung.fort_gate or (self.fort_rate() is not None and self.fort_rate() >= self.rung.fort_gate)
        if forts_held and all(m is not None and m >= self.advance for m in means.values()):
            if self.rung.name not in self.held:
                self.held[self.rung.name] = {"rung": self.position, "agent_steps": int(agent_steps),
                                             "cpu_seconds": float(cpu_seconds), "hidden": means, "fort": self.fort_rate()}  # fmt: skip
            if self.position + 1 < len(self.rungs):
                return self._move(+1, "advance", means, agent_steps, cpu_seconds)
        return None

    def _move(self, step: int, why: str, means: dict, agent_steps: int, cpu_seconds: float) -> str:
        self.events.append({"agent_steps": int(agent_steps), "cpu_seconds": float(cpu_seconds), "from": self.position,
                            "to": self.position + step, "why": why, "hidden": means, "fort": self.fort_rate()})  # fmt: skip
        self.position += step
        for window in (*self.windows.values(), self.forts):
            window.clear()
        return why

    def state(self) -> dict:
        """What a resumed training needs (JSON): position, windows, held rungs, events, settings."""
        return {"rungs": [r.to_json() for r in self.rungs], "advance": self.advance, "retreat": self.retreat,
                "episodes": self.episodes, "groups": None if self.groups is None else list(self.groups), "position": self.position,
                "windows": {g: list(w) for g, w in self.windows.items()}, "forts": list(self.forts), "held": self.held,
                "events": self.events}  # fmt: skip

    def with_rungs(self, rungs, advance: float, retreat: float, episodes: int) -> "Ladder":
        """This ladder with other rungs and gate (a resume whose recipe changed its ladder): the rungs
        up to the one it stands on keep their names and order (so the moves and held rungs, which
        name positions, stay true), that rung may change its knobs and every later rung may change;
        it keeps its held rungs and moves, and the current rung's windows only where that rung and
        the window length are unchanged (else they measured another start); the same rungs and gate
        give the same ladder. Anything else is a ValueError naming ``ladder``."""
        rungs = tuple(rungs)
        names, kept = [r.name for r in rungs], [r.name for r in self.rungs[: self.position + 1]]
        if names[: self.position + 1] != kept:
            raise ValueError(f"ladder: the resumed training stands on rung {self.rung.name!r} (position {self.position}); "
                             f"allowed: a ladder that starts with the same rungs up to it, {kept}, and changes only "
                             f"that rung's knobs or later rungs (got {names})")  # fmt: skip
        moved = Ladder(rungs, advance, retreat, episodes, self.groups, self.position)
        if rungs[self.position] == self.rung and moved.episodes == self.episodes:
            for group, window in self.windows.items():
                moved.windows.setdefault(group, deque(maxlen=moved.episodes)).extend(window)
            moved.forts.extend(self.forts)
        moved.held, moved.events = dict(self.held), list(self.events)
        return moved

    @classmethod
    def from_state(cls, state: dict) -> "Ladder":
        ladder = cls([Rung.from_json(r) for r in state["rungs"]], state["advance"], state["retreat"], state["episodes"],
                     state["groups"], state["position"])  # fmt: skip
        for group, values in state.get("windows", {}).items():
            ladder.windows.setdefault(group, deque(maxlen=ladder.episodes)).extend(values)
        ladder.forts.extend(state.get("forts", []))
        ladder.held, ladder.events = dict(state.get("held", {})), list(state.get("events", []))
        return ladder
