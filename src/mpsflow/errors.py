"""The errors a user sees as one line (the command line turns them into exit status 2)."""


class ParameterError(ValueError):
    """A parameter is unknown or has a bad value; the message is one line for users."""
