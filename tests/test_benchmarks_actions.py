"""The actions benchmark's table rows (formatting only; the benchmark itself runs episodes)."""

from benchmarks.bench_actions import _row


def test_a_row_without_pinches_shows_a_dash_not_nan():
    result = {"counts": {"rejected": 0, "contact": 2}, "points": {"touch": [3, 5], "pinch": []},
              "executed_points": [3, 5], "first3": 8, "displacement": [0.0004, 0.0006],
              "times": {"touch": [(1.5, 2.7)], "pinch": []}}
    row = _row("can        random   after  ", 2, result)
    assert "nan" not in row
    fields = row.split()
    assert fields[6:9] == ["4.0", "-", "4.0"]  # points per touch, per pinch, per action
    assert fields[10] == "0.60"  # the largest displacement, mm
