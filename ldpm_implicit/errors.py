"""The one exception a user's mistake raises; the CLI prints it as one line, exit code 2."""


class CaseError(ValueError):
    """Invalid input: the message names the field and the allowed range."""
