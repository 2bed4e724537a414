"""docs/validation.md's tables of tests are what the tests' markers and docstrings say, its rung tables what
docs/tradeoff/rungs.json holds."""

from validation_tables import DOC, rewritten, marked_tests


def test_the_tables_in_docs_validation_equal_the_markers_and_the_trade():
    text = DOC.read_text()
    assert rewritten(text) == text, "run python tests/validation_tables.py --write"


def test_every_validation_test_names_its_source():
    assert [name for name, _, source in marked_tests()["validation"] if not source] == []
