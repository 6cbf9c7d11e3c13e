"""Seeded trajectories of every env and version replay bit for bit (see :mod:`trajectory_digests`).

The digests were recorded on main at 9beaed5, before issue 28 moved each env's knowledge into
its folders; a refactoring leaves them as they are. A change of dynamics, rewards,
observations or drawing is a new env version (PettingZoo's rule), with its own digest here.
"""

from __future__ import annotations

import pytest

from trajectory_digests import CASES, parallel_digest, vector_digest

RECORDED = {
    'warehouse_v0 garment': 'dd57acb4b3ef2e6a90ab3adf8c5e7a2b44a1a60046d20ef828201fa2db712cde',
    'warehouse_v0 tiny 1 robot': 'c1e1330453eb42b1cb2193d5c42540899c3c40f3aaefe763294bd041172af76b',
    'warehouse_v0 large 8 robots agent_id': 'a66796135fde9b4e877194a8f7cee4591106678851c20d42bab5c73edda0fb97',
    'warehouse_v0 continuous': 'cb48f318b7814890605008f506ad4bd14395b22eb3331c0dbabc9e29453fda08',
    'warehouse_v0 batch task': '54875def2eec4ad95ef6ff48baba072d26930996869b00ddd0e56ecec84afd52',
    'warehouse_v0 vector 4': '81d35a9785240376e0ebf11f70b67ebee4e1d893c7a4b415dfac47585849ff7a',
    'hide_and_seek_v0': 'eca7fe839304f98f612d9fc109e6ba03f57e7026df1fe9577ad87be2e209323d',
    'hide_and_seek_v1': 'aa6860e94faef75ff23419de86d4699a3c364f75ece848ac79cf099a9e657051',
    'hide_and_seek_v1 random doors': '1a9616b42104eb010a81c8f6ed2d323ff5333c705b5213fe5554145210715591',
    'hide_and_seek_v1 vector 4': 'f3cdde28fe0f80d8b2cad64f91ad5b9e4fed90065e642b343912871d459d58c7',
}


@pytest.mark.parametrize("name, module, kwargs, kind, steps", CASES, ids=[case[0] for case in CASES])
def test_seeded_trajectories_replay_bit_for_bit(name, module, kwargs, kind, steps):
    digest = (parallel_digest if kind == "parallel" else vector_digest)(module, kwargs, steps)
    assert digest == RECORDED[name], f"{name}: the trajectory changed (a new env version, or a refactoring that is not one)"


def test_every_case_has_a_recorded_digest():
    assert set(RECORDED) == {case[0] for case in CASES}
