"""Alias kept for import paths that users, logs and handler strings name (``rhino_hil.handlers:HoldHandler``).

The handlers live in :mod:`rhino_hil.testing.handlers`.
"""

from rhino_hil.testing.handlers import *  # noqa: F403
from rhino_hil.testing.handlers import __all__  # noqa: F401
