"""Exceptions of the bring-up: one root, so a caller can catch everything it raises."""

from __future__ import annotations


class SnakeBringupError(Exception):
    """Root of every error the bring-up raises."""


class OptionError(SnakeBringupError):
    """A command-line option is not usable (exit 2, nothing started)."""


class StartError(SnakeBringupError):
    """A process of the graph could not be started, or did not become ready in time."""
