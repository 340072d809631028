"""What every ``rptrack`` command shares: one-line errors, output levels (``--quiet``/``--verbose``) and checks
of options that several commands take.

Results go to stdout and everything else (errors, warnings, progress, log messages) to stderr, so that
``rptrack track ... > log.txt`` or a pipe gets the results alone. ``--quiet`` leaves only the results and
the errors; ``--verbose`` adds the pipeline's log messages (``-vv`` its debug messages).
"""

from __future__ import annotations

import logging
import math
import re
import sys
from pathlib import Path
from typing import Annotated

import typer
from typer.core import TyperCommand

Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="Print only the results and errors: no progress, "
                                     "no warnings, no notes.")]
Verbose = Annotated[int, typer.Option("--verbose", "-v", count=True, help="Also print the pipeline's log "
                                      "messages on stderr (-vv: its debug messages too).")]

_level = {"quiet": False}


def fail(message: str, code: int = 2):
    """A user mistake: one line on stderr and a non-zero exit, no traceback."""
    typer.echo(f"rptrack: error: {message}", err=True)
    raise typer.Exit(code)


def warn(message: str):
    """A warning: one line on stderr, unless --quiet."""
    if not _level["quiet"]:
        typer.echo(f"rptrack: warning: {message}", err=True)


def note(message: str):
    """Information that is not a result (what is being done, where files went): stdout, unless --quiet."""
    if not _level["quiet"]:
        typer.echo(message)


def result(message: str):
    """A result: always on stdout."""
    typer.echo(message)


class _StderrHandler(logging.StreamHandler):
    """A handler that writes to whatever ``sys.stderr`` is when a message comes (a test runner swaps it)."""

    def __init__(self):
        super().__init__(sys.stderr)

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, _value):
        pass


class _Format(logging.Formatter):
    def format(self, record):
        kind = record.levelname.lower()
        text = record.getMessage()
        return f"rptrack: {kind}: {text}" if record.levelno >= logging.WARNING else f"rptrack: {record.name}: {text}"


def set_output(quiet: bool = False, verbose: int = 0):
    """The output level of this command: the ``rptrack`` loggers' messages on stderr as one line each,
    warnings and up by default, none with ``quiet``, info (debug) with ``verbose`` 1 (2)."""
    if quiet and verbose:
        fail("--quiet and --verbose contradict each other: give one")
    _level["quiet"] = quiet
    logger = logging.getLogger("rptrack")
    for h in [h for h in logger.handlers if isinstance(h, _StderrHandler)]:
        logger.removeHandler(h)
    handler = _StderrHandler()
    handler.setFormatter(_Format())
    handler.setLevel(logging.ERROR if quiet else logging.DEBUG if verbose else logging.WARNING)
    logger.addHandler(handler)  # propagation stays on: an application's own handlers still get the records
    logger.setLevel(logging.DEBUG if verbose >= 2 else logging.INFO if verbose else logging.NOTSET)
    if quiet:
        import warnings

        warnings.simplefilter("ignore")


def quiet() -> bool:
    return _level["quiet"]


def check_up(up: str | None, extrinsics):
    """--up names one of the six axes, and only where the floor is searched (not with --extrinsics)."""
    from rptrack.sensors.floor import parse_up

    try:
        parse_up(up)
    except ValueError as e:
        fail(f"--up: {e}")
    if up is not None and extrinsics is not None:
        fail("--up is for finding the floor under a sensor without a pose; --extrinsics gives the poses: use one")


def check_tolerance(tolerance: float, what: str):
    """A stamp tolerance must be a finite number of seconds, zero (exact stamps) or more."""
    if not (math.isfinite(tolerance) and tolerance >= 0):
        fail(f"--tolerance must be 0 or more seconds ({what}), got {tolerance}")


PLOT_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg")


def check_plot_path(plot: Path):
    """The plot's suffix picks its format: refuse one matplotlib cannot write before any work is done."""
    if plot.suffix.lower().lstrip(".") not in PLOT_FORMATS:
        fail(f"--plot {plot}: give a file ending in {', '.join('.' + f for f in PLOT_FORMATS)}")


class PlainHelp(TyperCommand):
    """A command whose help names what each option takes by its metavar (FILE, S, N) and not by its Python
    type: typer prints ``<path>``, ``<float>``, ``<list[str]>`` after every argument and option otherwise,
    which tells a user nothing the metavar and the help do not."""

    def format_options(self, ctx, formatter):
        args, opts = [], []
        for param in self.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is None:
                continue
            name, text = record
            fill = "" if param.param_type_name == "argument" else " " + (param.metavar or (param.name or "").upper())
            name = _TYPE_LABEL.sub(fill, name)
            (args if param.param_type_name == "argument" else opts).append((name, text))
        if args:
            with formatter.section("Arguments"):
                formatter.write_dl(args)
        if opts:
            with formatter.section("Options"):
                formatter.write_dl(opts)


_TYPE_LABEL = re.compile(r" <[^<>]*>")
