"""Runnable scenarios, each a module with a ``run(...) -> dict`` function (see ``scenarios/`` in the repository)."""
