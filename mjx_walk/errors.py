"""The one user-error type, and the one did-you-mean suggester.

Every error a user can fix by changing what they typed or wrote (a config key, a spec, a path, a
device count, a directory that holds other results) is a :class:`UserError`; the command line
prints it as one line and exits with status 2 (``mjx_walk.cli.main``). The module-specific
classes (``ConfigError``, ``SpecError``, ...) subclass it, so callers can still catch them by name.
"""

from __future__ import annotations

import difflib
from typing import Iterable


class UserError(Exception):
    """Input the user can fix; the message names the key, file or value (CLI: exit status 2)."""


def did_you_mean(name: str, choices: Iterable[str], cutoff: float = 0.6) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices``, or an empty string."""
    hint = difflib.get_close_matches(name, list(choices), n=1, cutoff=cutoff)
    return f" (did you mean {hint[0]!r}?)" if hint else ""
