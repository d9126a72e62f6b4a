"""Errors and manners shared by the command-line modules (the errors themselves: ``orchestrator.errors``)."""

import argparse
import re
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


def plain_text(docstring):
    """``docstring`` as a terminal shows it: reStructuredText's ``double backticks`` dropped (the module docstrings
    that serve as a command's description are written for the API reference too)."""
    return re.sub(r"``(.+?)``", r"\1", docstring, flags=re.S)


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr (exit status 2), like every other user error."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", WrapFormatter)
        if kwargs.get("description"):
            kwargs["description"] = plain_text(kwargs["description"])
        super().__init__(*args, **kwargs)

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def busy(text, stream=None):
    """Say on a terminal what a step that takes seconds is doing (building, drawing); silent otherwise."""
    stream = stream or sys.stderr
    if stream.isatty():
        stream.write(f"{text}\n")
        stream.flush()
