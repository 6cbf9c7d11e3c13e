"""Joints out of the space between two bodies that are not dynamic, as a pickled arena keeps them.

:class:`marl.arena.Arena` makes a rigidly pinned agent or a rigidly frozen box kinematic and takes its
drive or floor-friction joints out of the space until it is released; the joints are kept, to be put
back as they were. Such a joint joins two bodies that are not dynamic (a kinematic control body or
the static body, and the kinematic agent or box), and pymunk refuses to build one
(``Constraint._set_bodies``: "At least one of the two bodies attached to a constraint must be
DYNAMIC"), so it cannot unpickle it. :class:`DetachedJoint` stands in for it in a copy: pymunk's own
description of the joint (``Constraint.__getstate__``: class, bodies, anchors / phase / ratio,
``max_force``, ``max_bias``, ``error_bias``, ``collide_bodies``), whose settable fields may be read
and set as the joint's, built into the joint (:meth:`DetachedJoint.build`) when it goes back into
the space, by which time the arena has made its body dynamic again. Nothing in the copy's Chipmunk
world is touched meanwhile (no body changes type in it, which the live arena's does not do either).

What pymunk does not expose is lost: the joint's accumulated impulse (Chipmunk's ``jAcc``, which
warm-starts the solver; ``Constraint.impulse`` is read-only, and only a magnitude). The built joint
starts from 0, as every joint in a space pymunk copies does.
"""

from __future__ import annotations

import pymunk


class DetachedJoint:
    """Pymunk's description of ``joint``, a joint out of the space, to be built again by :meth:`build`."""

    def __init__(self, joint: pymunk.Constraint):
        self.__dict__["kind"] = type(joint)
        self.__dict__["state"] = joint.__getstate__()

    @staticmethod
    def of(joint):
        """``joint`` itself, or its description when both its bodies are not dynamic (pymunk could not unpickle it)."""
        if isinstance(joint, pymunk.Constraint) and pymunk.Body.DYNAMIC not in (joint.a.body_type, joint.b.body_type):
            return DetachedJoint(joint)
        return joint

    @staticmethod
    def built(joint) -> pymunk.Constraint:
        """``joint`` itself, or the joint a description stands for (once one of its bodies is dynamic again)."""
        return joint.build() if isinstance(joint, DetachedJoint) else joint

    def build(self) -> pymunk.Constraint:
        joint = self.kind.__new__(self.kind)
        joint.__setstate__(self.state)
        return joint

    def _field(self, name: str) -> tuple[list, int]:
        if name.startswith("__") or "state" not in self.__dict__:
            raise AttributeError(name)
        for part in ("general", "init", "custom"):
            fields = self.state[part]
            for i, (key, _) in enumerate(fields):
                if key == name:
                    return fields, i
        raise AttributeError(f"{self.kind.__name__} out of the space has no field {name!r}")

    def __getattr__(self, name: str):
        fields, i = self._field(name)
        return fields[i][1]

    def __setattr__(self, name: str, value) -> None:
        fields, i = self._field(name)
        fields[i] = (name, value)
