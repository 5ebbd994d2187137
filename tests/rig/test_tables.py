"""The human output's table formatter (``rig.tables``): columns as wide as their widest
cell, numbers right-aligned, text left-aligned, cut where asked, cells written as text."""

import pytest

from rig.tables import cell_text, mapping_rows, table


def test_columns_align_numbers_right_and_text_left():
    text = table(("name", "median us", "ok"), [("PD", 7.25, True), ("PD-AFC-LS-QC", 12.5, False)])
    lines = text.splitlines()
    assert lines == [
        "name          median us  ok",
        "PD                 7.25  yes",
        "PD-AFC-LS-QC       12.5  no",
    ]
    # every line's columns start where the header's do
    starts = [lines[0].index("median"), lines[0].index("ok")]
    for line in lines[1:]:
        assert line[starts[1] :].strip() in ("yes", "no")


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


def test_mapping_rows_take_each_keys_columns():
    rows = mapping_rows({"PD": {"p50": 1.0, "p99": 2.0}, "AFC": {"p50": 3.0}}, ("p50", "p99"))
    assert rows == [["PD", 1.0, 2.0], ["AFC", 3.0, None]]
