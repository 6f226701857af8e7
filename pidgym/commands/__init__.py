"""Implementations of the ``pidgym`` sub-commands (one module per plant or command)."""
