"""Frozen records that plugins return from their hooks."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass

from sosbox.core.template import FamilyTemplate

__all__ = ["CliCommand", "ConstraintFamilySpec"]


@dataclass(frozen=True)
class ConstraintFamilySpec:
    """A named constraint family.

    ``build()`` returns the numeric template; it is called only when the family
    is used, so registering a family costs nothing at start-up.
    """

    name: str
    build: Callable[[], FamilyTemplate]
    description: str = ""


@dataclass(frozen=True)
class CliCommand:
    """A ``sosbox`` subcommand.

    ``configure(parser)`` adds its arguments; ``run(args)`` executes it and
    returns the exit status.  Errors it raises that derive from
    :class:`~sosbox.errors.SosboxError` become one line on stderr and status 2.
    """

    name: str
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
