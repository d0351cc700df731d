"""The hostile-device suite reuses the link tests' scripted pty peer."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "rhino_hil" / "link"))
