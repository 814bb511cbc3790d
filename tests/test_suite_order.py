"""The suite's order (tests/conftest.py): every costly test file is ranked."""

import re
from pathlib import Path

from conftest import FILE_SECONDS

TESTS = Path(__file__).resolve().parent
SLOW = re.compile(r"^\s*(@pytest\.mark\.slow|pytestmark\s*=.*pytest\.mark\.slow)", re.MULTILINE)


def test_every_file_with_slow_tests_is_ranked():
    """A file with real runs (`slow`) that FILE_SECONDS does not list would be
    handed out last, and one process would run on alone: each is listed."""
    slow = {path.stem for path in TESTS.glob("test_*.py")
            if SLOW.search(path.read_text(encoding="utf-8"))}
    assert slow - set(FILE_SECONDS) == set()


def test_the_ranking_names_only_files_that_exist():
    assert set(FILE_SECONDS) <= {path.stem for path in TESTS.glob("test_*.py")}
