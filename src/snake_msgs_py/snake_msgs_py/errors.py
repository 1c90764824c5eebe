"""Exceptions of snake_msgs_py: one root, so callers can catch the package's failures."""


class SnakeMsgsError(Exception):
    """Root of every error raised by snake_msgs_py."""


class ContractError(SnakeMsgsError, ValueError):
    """A message or value breaks the ROS contract (names, lengths, units, finiteness)."""


class BagError(SnakeMsgsError):
    """A bag cannot be written or read."""


class ConfigurationError(SnakeMsgsError, ValueError):
    """A node's start-up configuration is unusable; the message names the parameter and value.

    Every package's own configuration errors derive from it as well, so that ``spin.run``
    treats bad configuration the same way in every node: one log line, exit code 2.
    """


class CdrError(ContractError, BagError):
    """Serialised bytes that do not decode as their type: a broken message, on a topic or in a bag."""
