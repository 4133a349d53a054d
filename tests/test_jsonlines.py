"""The one JSON-lines reader: numbered records, blank lines skipped, bad lines reported
(not raised) with the decoder's message and column."""

from faced import jsonlines


def test_records_number_lines_and_report_bad_ones():
    lines = ['{"a": 1}\n', "\n", "  [2, 3]  \n", '{"cut": \n', "4"]
    out = list(jsonlines.records(lines))
    assert [n for n, _ in out] == [1, 3, 4, 5]
    assert out[0][1] == {"a": 1} and out[1][1] == [2, 3] and out[3][1] == 4
    bad = out[2][1]
    assert isinstance(bad, jsonlines.BadLine)
    assert bad.text == '{"cut":' and bad.colno == 8 and "Expecting value" in bad.msg
