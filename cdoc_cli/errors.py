"""The one error type that reaches the user as a single line and exit code 2."""

from __future__ import annotations


class InputError(Exception):
    """Bad input: names the file (or option) and the YAML path, and says what was expected."""

    def __init__(self, source: str, path: str, message: str):
        self.source = source
        self.path = path
        self.message = message
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f"{self.source}: {self.path}" if self.path else self.source
        return f"{where}: {self.message}"
