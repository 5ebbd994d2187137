"""The human output's table formatter (``rig.tables``): columns as wide as their widest
cell, numbers right-aligned, text left-aligned, cut where asked, cells written as text."""

import pytest

from rig.tables import cell_text, stats_table, table


def test_columns_align_numbers_right_and_text_left():
    text = table(("name", "median us", "ok"), [("PD", 7.25, True), ("PD-AFC-LS-QC", 12.5, False)])
    assert text.splitlines() == [
        "name          median us  ok",
        "PD                 7.25  yes",
        "PD-AFC-LS-QC       12.5  no",
    ]


def test_a_column_of_numbers_is_right_aligned_with_its_heading_and_its_gaps():
    text = table(("scheme", "p99"), [("PD", 33.28), ("AFC", None), ("QC", 12323.0)])
    assert text.splitlines() == ["scheme     p99", "PD       33.28", "AFC", "QC      12,323"]


def test_a_capped_column_is_cut_and_trailing_spaces_dropped():
    text = table(("id", "fault"), [("a", "x" * 30), ("bb", "")], max_widths={1: 10}, indent="  ")
    assert text.splitlines() == ["  id  fault", "  a   " + "x" * 10, "  bb"]


def test_cells_are_written_as_people_read_them():
    assert [cell_text(v) for v in (None, 1234567, 0.000123456, 123456.7, float("nan"), "s")] == [
        "",
        "1,234,567",
        "0.0001235",
        "123,457",
        "nan",
        "s",
    ]


def test_a_row_of_the_wrong_length_is_refused():
    with pytest.raises(ValueError, match="a row of 1 cells under a header of 2"):
        table(("a", "b"), [("x",)])


def test_a_stats_table_has_a_column_per_statistic_of_each_group():
    runs = {
        "off": {"lateness_us": {"p50": 3.5, "p99": 20.0}, "compute_us": {"p50": 40.0}, "missed": 0},
        "watched": {"lateness_us": {"p50": 4.0, "p99": 31.25}, "compute_us": {"p50": 41.5}, "missed": 2},
    }
    groups = (("lateness_us", "lateness us"), ("compute_us", "compute us"))
    text = stats_table("watchers", runs, groups, (("missed", "missed"),), indent="")
    assert text.splitlines() == [
        "watchers  lateness us p50  lateness us p99  compute us p50  missed",
        "off                   3.5               20              40       0",
        "watched                 4            31.25            41.5       2",
    ]
    assert "{" not in text  # never a dict's repr
