"""benchmarks/confirm_together.py: a policy whose UAVs take their last-chance looks together
(docs/training.md's "Where the errors come from")."""

import numpy as np

KWARGS = {"grid_shape": (5, 5), "n_uavs": 3, "n_targets": 1, "p": 0.7, "q": 0.3,
          "theta_plus": 0.9, "start": "ground_station"}  # fmt: skip


def _wrapped(reach):
    from baselines.base import make_policy
    from benchmarks.confirm_together import ConfirmTogether

    return ConfirmTogether(make_policy("random"), reach)


def test_a_rule_that_never_waits_changes_no_move():
    """With no teammate near enough to wait for, the wrapper is the wrapped policy, move for
    move (the same figures over whole episodes)."""
    from baselines.base import make_policy
    from benchmarks.error_sources import error_sources

    alone = error_sources(make_policy("random"), KWARGS, episodes=20, seed=1)
    assert error_sources(_wrapped(-1), KWARGS, episodes=20, seed=1) == alone


def test_last_chance_looks_are_taken_together():
    """Waiting for a teammate makes most last-chance looks at empty cells pairs (fused, so a
    positive and a negative cancel), where the wrapped random walk takes almost all alone; the
    error rate falls with it."""
    from baselines.base import make_policy
    from benchmarks.error_sources import error_sources

    alone = error_sources(make_policy("random"), KWARGS, episodes=150, seed=2)
    paired = error_sources(_wrapped(np.inf), KWARGS, episodes=150, seed=2)
    assert alone["last_chance_together"] < 0.2 * alone["looks_last_chance"]
    assert paired["last_chance_together"] > 0.6 * paired["looks_last_chance"]
    assert paired["error"] < alone["error"]


def test_the_command_prints_both_rows(capsys):
    from benchmarks.confirm_together import main

    argv = ["--base", "random", "--grid", "4x4", "--n-uavs", "2", "--episodes", "2"]
    assert main(argv) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "4x4, A = 2, 2 episodes from seed 0"
    assert out[1].startswith("random: mean_time ")
    assert out[2].startswith("random confirming together: mean_time ")
