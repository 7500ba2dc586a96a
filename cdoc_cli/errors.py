"""The one error type that reaches the user as a single line and exit code 2."""

from __future__ import annotations


def printable(text: str) -> str:
    """`text` with every control character (newlines, terminal escapes) shown escaped, so
    a message stays one line and a crafted key cannot drive the user's terminal."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class InputError(Exception):
    """Bad input: names the file (or option) and the YAML path, and says what was expected."""

    def __init__(self, source: str, path: str, message: str):
        self.source = source
        self.path = path
        self.message = message
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f"{self.source}: {self.path}" if self.path else self.source
        return printable(f"{where}: {self.message}")
