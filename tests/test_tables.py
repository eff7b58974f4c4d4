"""The one table formatter: alignment, missing values, per-column formats (against hand-written
expected text)."""

from mjx_walk.tables import format_table


def test_columns_align_right_none_and_nan_print_as_dash_a_missing_key_blank():
    rows = [{"a": 1, "b": 0.123456, "c": True}, {"a": 10, "b": float("nan"), "c": None}]
    assert format_table(rows, ["a", "b", "c", "d"]).splitlines() == [
        " a       b    c  d",
        "------------------",
        " 1  0.1235  yes   ",
        "10       -    -   ",
    ]


def test_per_column_format_header_and_no_rule():
    rows = [{"rate": 2.5e6}, {"rate": None}]
    out = format_table(rows, [("rate", "M/s", lambda v: f"{v / 1e6:.2f}")], min_width=6, rule=False)
    assert out.splitlines() == ["   M/s", "  2.50", "     -"]
