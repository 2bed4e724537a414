"""docs/validation.md's tables of tests are what the tests' markers and docstrings say."""

from validation_tables import DOC, rewritten, tests_by_kind


def test_the_tables_in_docs_validation_equal_the_markers():
    text = DOC.read_text()
    assert rewritten(text) == text, "run python tests/validation_tables.py --write"


def test_every_validation_test_names_its_source():
    assert [name for name, _, source in tests_by_kind()["validation"] if not source] == []
