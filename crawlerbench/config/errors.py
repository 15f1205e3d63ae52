"""One error type for every user mistake in a YAML file, rendered as one line per problem."""

from __future__ import annotations

from ..errors import InputError


class ConfigError(InputError):
    """A profile or scenario that cannot be used.

    ``problems`` holds one ``FILE: path.to.field: expected ..., found ...`` line per problem, so the
    CLI can print all of them at once and exit non-zero without a traceback.
    """

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))

    def lines(self) -> list[str]:
        return list(self.problems)
