"""Errors that reach the user as messages, never as tracebacks."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Diagnostic:
    """One problem in an input file, formatted ``FILE:LINE:COL: dotted.key: message``."""

    file: str
    line: int
    col: int
    key: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}: {self.key}: {self.message}"


class UserError(Exception):
    """Bad input.  The CLI prints each message on its own line and exits with code 2."""

    def __init__(self, messages: str | list[object]) -> None:
        self.messages = [messages] if isinstance(messages, str) else [str(m) for m in messages]
        super().__init__("\n".join(self.messages))
