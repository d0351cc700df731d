"""Alias kept for import paths that users, logs and handler strings name (``rhino_hil.app:ImpedanceApp``).

The controller application lives in :mod:`rhino_hil.teach.application`.
"""

from rhino_hil.teach.application import *  # noqa: F403
from rhino_hil.teach.application import ImpedanceApp, __all__  # noqa: F401
