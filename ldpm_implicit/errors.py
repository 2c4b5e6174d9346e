"""The one exception a user's mistake raises; the CLI prints it as one line, exit code 2."""


class CaseError(ValueError):
    """Invalid input: the message names the field and the allowed range."""


def registered(registry: dict, key: str, field: str):
    """``registry[key]``, or a CaseError naming ``field`` (e.g. "[loading] kind") and the
    registered names."""
    if key not in registry:
        raise CaseError(f"{field} = {key!r}: must be one of "
                        + ", ".join(repr(k) for k in registry))
    return registry[key]
