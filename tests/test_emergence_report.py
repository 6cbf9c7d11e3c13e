"""The emergence recipe's report (policies.hide_and_seek.emergence): the GIFs of the phase ends."""

from pathlib import Path

from policies.hide_and_seek.emergence import phase_gifs


def test_phases_at_the_same_checkpoint_share_one_gif():
    """Two phase ends nearest the same checkpoint get one GIF: the later phase names the earlier's
    file and says whose it is; a phase at a checkpoint of its own keeps its own file."""
    early, late = Path("chunks/policy_1000000.zip"), Path("chunks/policy_3000000.zip")
    assert phase_gifs({"chasing": early, "shelter": late, "final": late}) == {
        "chasing": {"agent_steps": 1_000_000, "gif": "phase_chasing.gif"},
        "shelter": {"agent_steps": 3_000_000, "gif": "phase_shelter.gif"},
        "final": {"agent_steps": 3_000_000, "gif": "phase_shelter.gif", "shared_with": "shelter"},
    }
    shared = phase_gifs({"chasing": early, "shelter": early, "final": early})
    assert {entry["gif"] for entry in shared.values()} == {"phase_chasing.gif"}
    assert [entry.get("shared_with") for entry in shared.values()] == [None, "chasing", "chasing"]
    apart = phase_gifs({"chasing": early, "final": late})
    assert [entry["gif"] for entry in apart.values()] == ["phase_chasing.gif", "phase_final.gif"]
    assert not any("shared_with" in entry for entry in apart.values())
