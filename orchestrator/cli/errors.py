"""Errors and manners shared by the command-line modules (the errors themselves: ``orchestrator.errors``)."""

import argparse
import sys

from ..errors import Interrupted, UserError

__all__ = ["UserError", "Interrupted", "OneLineParser", "HelpFormatter", "WrapFormatter", "busy"]


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """A description as written (plain text laid out by hand: examples, tables); a wider option column."""

    def __init__(self, prog):
        super().__init__(prog, max_help_position=34)


class WrapFormatter(argparse.HelpFormatter):
    """A one-paragraph description, wrapped; a wider option column."""

    def __init__(self, prog):
        super().__init__(prog, max_help_position=34)


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr (exit status 2), like every other user error."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", WrapFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def busy(text, stream=None):
    """Say on a terminal what a step that takes seconds is doing (building, drawing); silent otherwise."""
    stream = stream or sys.stderr
    if stream.isatty():
        stream.write(f"{text}\n")
        stream.flush()
