"""ament_flake8 over the package with ament's own configuration (ament_flake8.ini)."""

from ament_flake8.main import main_with_errors
from lint_targets import build_outputs, ROOT
import pytest


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    monkeypatch.chdir(ROOT)
    rc, errors = main_with_errors(argv=['.', '--exclude', *build_outputs()])
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)
