"""The warehouse's station rules: pick up / deliver on entering, the delivery potential."""

from envs.warehouse.stations import after_move, delivery_potential
from envs.warehouse import layouts


def test_delivery_potential_counts_the_path_left_in_the_cycle():
    plan = layouts.builtin("tiny")
    empty, loaded = delivery_potential(plan)
    # Shortest Cutting -> Makeup path on tiny: 3 cells along the top row.
    assert empty[2, 0] == -(2 + 3) and empty[0, 0] == -3
    assert loaded[0, 0] == -3 and loaded[0, 3] == 0 and loaded[2, 3] == -2
    assert empty[1, 1] == 0 and loaded[1, 1] == 0  # the obstacle


def test_after_move_picks_on_entering_cutting_and_delivers_on_entering_makeup():
    plan = layouts.builtin("tiny")  # C..M / .#.. / R...
    assert after_move(plan, (0, 1), False, (0, 0)) == (True, False)  # enters Cutting empty: picks up
    assert after_move(plan, (0, 1), True, (0, 0)) == (True, False)  # enters Cutting loaded: nothing
    assert after_move(plan, (0, 2), True, (0, 3)) == (False, True)  # enters Makeup loaded: delivers
    assert after_move(plan, (0, 2), False, (0, 3)) == (False, False)  # enters Makeup empty: nothing
    assert after_move(plan, (0, 0), False, (0, 0)) == (False, False)  # staying on a station does nothing
    assert after_move(plan, (0, 3), True, (0, 3)) == (True, False)
