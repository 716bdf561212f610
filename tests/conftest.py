"""Shared test set-up: the tests' reference implementations are importable as `reference`."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
