"""``marl`` refuses bad input with one line that names the flag the user typed (never the config
field behind it), in one wording for every command, before anything runs."""

import pytest

from marl.app.cli import main


def marl(*args, capsys):
    """Run ``marl ARGS`` in this process: (exit status, stdout, stderr)."""
    status = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.parametrize(
    "args, message",
    [
        (["train", "warehouse", "--robots", "0"], "marl train: error: --robots: must lie in [1, 1000000], got 0"),
        (["render", "warehouse", "--robots", "0"], "marl render: error: --robots: must lie in [1, 1000000], got 0"),
        (["train", "warehouse", "--layout", "tiny", "--robots", "12"], "--robots: layout 'tiny' has 11 free cells, so --robots must lie in [1, 11], got 12"),
        (["render", "warehouse", "--max-cycles", "0"], "marl render: error: --max-cycles: must lie in [1, 1000000000], got 0"),
        (["train", "warehouse", "--steps", "0"], "marl train: error: --steps: must be an integer >= 1, got 0"),
        (["render", "warehouse", "--steps", "0"], "marl render: error: --steps: must be an integer >= 1, got 0"),
        (["render", "warehouse", "--seed", "-1"], "marl render: error: --seed: must be an integer >= 0, got -1"),
        (["train", "warehouse", "--seed", "-1"], "marl train: error: --seed: must be an integer >= 0, got -1"),
        (["eval", "runs-nowhere", "--episodes", "0"], "marl eval: error: --episodes: must be an integer >= 1, got 0"),
        # Another env's options are refused, naming the env they belong to (the parser offers every env's).
        (["train", "hide_and_seek", "--robots", "3", "--slip", "0.3"], "marl train: error: --robots: an option of warehouse, not of hide_and_seek"),
        (["train", "hide_and_seek", "--shaping", "0.1"], "marl train: error: --shaping: an option of warehouse, not of hide_and_seek"),
        (["render", "hide_and_seek", "--slip", "0.3"], "marl render: error: --slip: an option of warehouse, not of hide_and_seek"),
        (["train", "warehouse", "--hiders", "2"], "marl train: error: --hiders: an option of hide_and_seek, hide_and_seek_v0 and hide_and_seek_v2, not of warehouse"),
        (["train", "hide_and_seek_v0", "--random-doors"], "marl train: error: --random-doors: an option of hide_and_seek and hide_and_seek_v2, not of hide_and_seek_v0"),
    ],
)
def test_errors_name_the_flag_in_one_wording(tmp_path, capsys, args, message):
    status, _, err = marl(*args, "--out", tmp_path / "o", capsys=capsys) if args[0] != "eval" else marl(*args, capsys=capsys)
    assert status == 2
    assert err.strip() == message or message in err, err
    assert "n_robots" not in err and "max_cycles" not in err


@pytest.mark.parametrize(
    "args, message",
    [
        (["train", "warehouse", "--algo", "xyz"],
         "marl train: error: argument --algo: invalid choice: 'xyz' (choose from 'ppo', 'iql') (`marl train --help` lists the options)"),
        (["train"], "marl train: error: the following arguments are required: env (`marl train --help` lists the options)"),
        (["render", "warehouse", "--steps", "abc"],
         "marl render: error: argument --steps: invalid int value: 'abc' (`marl render --help` lists the options)"),
        (["bogus"], "marl: error: argument COMMAND: invalid choice: 'bogus' (choose from 'render', 'train', 'eval', 'solve') "
                    "(`marl --help` lists the options)"),
    ],
)
def test_what_argparse_refuses_is_one_line_that_points_at_help(capsys, args, message):
    with pytest.raises(SystemExit) as exit_:
        main(args)
    assert exit_.value.code == 2
    assert capsys.readouterr().err == message + "\n"  # one line: no page of usage before it
