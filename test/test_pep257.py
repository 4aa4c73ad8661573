"""ament_pep257 over the package with the 'ament' convention (summary on the second line)."""

from ament_pep257.main import main
from lint_targets import build_outputs, ROOT
import pytest


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(monkeypatch):
    monkeypatch.chdir(ROOT)
    rc = main(argv=['.', '--exclude', *build_outputs()])
    assert rc == 0, 'Found code style errors / warnings'
