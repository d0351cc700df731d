"""Alias of :mod:`rhino_hil.testing.pytest_plugin` for ``-p rhino_hil.pytest_plugin`` and older installs.

The ``pytest11`` entry point names the new module; this one re-exports its hooks and fixtures.
"""

from rhino_hil.testing.pytest_plugin import (  # noqa: F401
    pytest_addoption,
    pytest_configure,
    rhino,
    rhino_port,
    rhino_raw,
    rhino_session,
    virtual_rhino,
)
