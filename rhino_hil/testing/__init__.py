"""Test and benchmark helpers that ship with the package: small cycle handlers and the
pytest plugin (fixtures for a virtual Rhino or a real board)."""
