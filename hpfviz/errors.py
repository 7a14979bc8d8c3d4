"""User-facing errors.  The CLI prints them as one line and exits 2; the API maps them to 422."""

from __future__ import annotations


class UserError(ValueError):
    """Bad input from the user (a file, a flag, a parameter): the message names the field and the limit."""


def format_validation_error(exc: Exception) -> str:
    """One readable line per problem from a pydantic ``ValidationError`` (or any exception)."""
    errors = getattr(exc, "errors", None)
    if callable(errors):
        parts = []
        for e in errors():
            loc = ".".join(str(p) for p in e.get("loc", ())) or "scenario"
            msg = e.get("msg", "invalid").removeprefix("Value error, ")
            parts.append(f"{loc}: {msg}")
        return "; ".join(parts)
    return str(exc)
