"""The one exception type that means "the user asked for something we cannot do".

The CLI turns it into a single `error: ...` line and exit code 2; everything else is a bug and keeps
its traceback.
"""


class UserError(Exception):
    """Bad input: unknown maze, cell in a wall, unreadable file, nonsense parameter."""
