"""Pytest setup shared by the test files."""

import pytest

# imported by the tests/test_control*.py files, and loaded by them as a fixture plugin: rewrite its asserts too
pytest.register_assert_rewrite("control_support")
