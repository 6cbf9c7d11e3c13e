"""Seeded trajectories of every env and version replay bit for bit (see :mod:`trajectory_digests`).

Three digests per case, so a change that is allowed to move one part cannot hide a change of
another:

- ``TRAJECTORIES`` (observations, rewards, terminations, truncations): recorded on main at
  9beaed5 as part of one combined digest, before issue 28 moved each env's knowledge into its
  folders, and split out at ab82ff5 (issue 32): there the old combined digest of every case
  still equalled its 9beaed5 record, and these are the same runs' trajectory parts. A change of
  dynamics, rewards or observations is a new env version (PettingZoo's rule), with its own
  digest here.
- ``INFOS`` (the numeric infos of every reset and step): re-recorded by issue 32, which gave
  every env the same numeric keys at reset and at every step (each env's version history in
  ``docs/envs/`` says what changed).
- ``FRAMES`` (a frame every 25 steps, for the cases with a render mode): the warehouse's
  recorded at ab82ff5; hide-and-seek's re-recorded by issue 32, whose frames gained a caption
  band with a key below the plan (``docs/envs/hide_and_seek.md``'s version history).
"""

from __future__ import annotations

import pytest

from trajectory_digests import CASES, parallel_digest, vector_digest

TRAJECTORIES = {
    'warehouse_v0 garment': 'c400a9511254cb43310cfa05ab3967b85070bed3760c426acabb7b2d6e101a9a',
    'warehouse_v0 tiny 1 robot': '09cd586bae276d094530b5bd8410fa2f474c0fa66fdfbf731340ca7f2194b86d',
    'warehouse_v0 large 8 robots agent_id': '5fbe0eae2f135d7f462f5324a70415a942c174be9ffbbbacd201e3f09a7beea7',
    'warehouse_v0 continuous': '52a317527bd0ff359902e84ebf6a67eaa64cce7877c70e8ccec3fd93cdaedc8b',
    'warehouse_v0 batch task': '7c2c6333c7278b26b3ab302c2f0d8bcb1af091fc6b41572bec80405c9fadd928',
    'warehouse_v0 vector 4': '81d35a9785240376e0ebf11f70b67ebee4e1d893c7a4b415dfac47585849ff7a',
    'hide_and_seek_v0': '1022d69bffbd57dc7bf796980f0a14498b47a82135c8fdb24101b56afae52c78',
    'hide_and_seek_v1': '1ac6727ef32a32b73fd3434ca37b0248f07807bac1a52b331cdb855d4d4659fc',
    'hide_and_seek_v1 random doors': 'c74590a2237a81d58927df820bd264e63f5df54bb5ebe1990f772a2acc2f6682',
    'hide_and_seek_v1 vector 4': 'f3cdde28fe0f80d8b2cad64f91ad5b9e4fed90065e642b343912871d459d58c7',
    'hide_and_seek_v2': '6f342f4a7617477fdf0b8338aaa632c5dded9f6bd68a6936d5668bc691e32e6b',
}

INFOS = {
    'warehouse_v0 garment': 'e6c28ebad50786a77873dba572ceab7303538b069adec109b65a904006394534',
    'warehouse_v0 tiny 1 robot': '3d949c65a8f748154f35dc33420911111e784aa3f35015a5fbf4f20d9a5658a9',
    'warehouse_v0 large 8 robots agent_id': '955940e4c2380ee9ffe1036850ec7da2af7107c48d052f05c70d0f1ef1e15215',
    'warehouse_v0 continuous': 'd182f8f1ee2698ca66cba2976bc1fcd518eb9d5327cf37a6e9f3556b866631f5',
    'warehouse_v0 batch task': '1d3c9817825fe867222a784ef85138ad15b2c982b649df01f0abf30b727d0858',
    'hide_and_seek_v0': '5ae73b8665795c6625dd8cad3fc04e8bf0f66fd2aba0e3b295a7f4e0809809f8',
    'hide_and_seek_v1': 'b90373215189308ffb356ffe6a21e8e16e8bf40bfaf0d81a0993c2dcf240292d',
    'hide_and_seek_v1 random doors': '245c1def13c38ec3d33840851895bb4ee6dc82d55874cd1ff672120c9738ffbc',
    'hide_and_seek_v2': '0aaad3680479538d97cbea245620dd91e339662fd2ae2e55971a2b1021ad7241',
}

FRAMES = {
    'warehouse_v0 garment': '235d10b7ef83bcf18b07ea920c67f54fd9f9b2c5db357d48bf917c79e88bf613',
    'hide_and_seek_v0': '1f56d72e5cc48768520dad74e5304a81ca012950ba956b2d6062c8fba182a94e',
    'hide_and_seek_v1': 'f0ed12df15a64503022947ffdecca7a3e462f25e8ddd6709617264cac76db948',
    'hide_and_seek_v2': '046d41439644f94bc981ed3bd0d0e607f2329940efe68f3ee7f3d511bbe46e9c',
}


@pytest.mark.parametrize("name, module, kwargs, kind, steps", CASES, ids=[case[0] for case in CASES])
def test_seeded_trajectories_replay_bit_for_bit(name, module, kwargs, kind, steps):
    trajectory, infos, frames = (parallel_digest if kind == "parallel" else vector_digest)(module, kwargs, steps)
    assert trajectory == TRAJECTORIES[name], f"{name}: the trajectory changed (a new env version, or a refactoring that is not one)"
    assert infos == INFOS.get(name), f"{name}: the infos changed (say so in the env's version history and re-record)"
    assert frames == FRAMES.get(name), f"{name}: the frames changed (say so in the env's version history and re-record)"


def test_every_case_has_a_recorded_digest():
    names = {case[0] for case in CASES}
    assert set(TRAJECTORIES) == names
    assert set(INFOS) | set(FRAMES) <= names
