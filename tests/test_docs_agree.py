"""The README and docs say what the code and the installed packages do (issue 12)."""

import importlib.metadata
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


def read(name: str) -> str:
    return (ROOT / name).read_text()


def test_readme_says_how_to_take_the_cpu_wheel_and_keeps_the_two_commands():
    readme = read("README.md")
    assert "pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu" in readme
    for marker in ("<!-- main-command -->", "<!-- test-command -->"):
        command = readme.split(marker, 1)[1].split("```bash\n", 1)[1].split("\n", 1)[0]
        assert "pip install torch==2.13.0 && pip install -e" in command  # as they run here


def test_eval_episodes_default_matches_the_readme_table():
    from marl.app.commands import eval as eval_command
    from marl.app.commands import train as train_command

    readme = read("README.md")
    episodes = int(re.search(r"(\d+) evaluation episodes of 500 steps per policy", readme).group(1))
    assert eval_command.DEFAULT_EPISODES == episodes
    import argparse

    parser = argparse.ArgumentParser()
    train_command.add_arguments(parser)
    assert parser.parse_args(["warehouse"]).eval_episodes == episodes


def test_benchmarks_quote_the_sb3_figure_of_their_own_learning_table():
    text = read("docs/benchmarks.md")
    learning = re.search(r"\| ppo \| [\d,]+ \| [\d.]+ \| \d+% \| \d+ \| ([\d,]+) \|", text).group(1)
    quoted = re.search(r"SB3 PPO on today's defaults, the batched env with 32 arenas:\s+([\d,]+) agent-steps\s+per CPU-second", text).group(1)
    assert quoted == learning


def test_distributed_doc_expects_the_ray_that_installs():
    try:
        installed = importlib.metadata.version("ray")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("Ray (the distributed extra) is not installed")
    expected = re.search(r"\n# (\S+) \S+\+cpu \S+\n", read("docs/distributed.md")).group(1)
    assert expected == installed
