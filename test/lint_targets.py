"""What the ament linters check: the whole package checkout, less what the builds make."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def build_outputs():
    """
    Return the folders of the checkout that colcon and setup.sh make, as absolute paths.

    The linters skip folders whose names start with '.' or '_' on their own (.venv, .cache,
    __pycache__); build, install and log are colcon's, interfaces/*/build an in-place build
    of the interface packages.
    """
    folders = [ROOT / name for name in ('build', 'install', 'log')]
    folders += sorted(ROOT.glob('interfaces/*/build'))
    return [str(folder) for folder in folders]
