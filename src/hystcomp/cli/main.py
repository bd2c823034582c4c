"""Entry point and error handling of the ``hystcomp`` command."""

from __future__ import annotations

import io
import os
import sys

import click

from .._version import __version__
from ..errors import HystcompError
from .demo import demo
from .excite import excite
from .export import export
from .identify import identify
from .reproduce import reproduce
from .simulate import simulate
from .sweep import sweep
from .tune import tune


class _Group(click.Group):
    """A group that turns library errors into exit status 2 with a one-line message."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except (HystcompError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
            raise click.UsageError(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="hystcomp")
def cli() -> None:
    """Model and compensate hysteresis in smart-material actuators.

    The route from an actuator to a tuned controller: excite (or bring a measured CSV) ->
    identify -> tune -> simulate. HYSTCOMP_QUICK=1 selects reduced settings everywhere.
    """


cli.add_command(demo)
cli.add_command(excite)
cli.add_command(export)
cli.add_command(identify)
cli.add_command(reproduce)
cli.add_command(simulate)
cli.add_command(sweep)
cli.add_command(tune)


class _PipeSafeStdout(io.TextIOBase):
    """stdout that goes quiet once its reader has gone (``hystcomp ... | head``): the command
    runs to the end and writes all its files, its remaining printout is dropped."""

    def __init__(self, stream) -> None:
        self._stream = stream
        self.closed_by_reader = False

    def write(self, text: str) -> int:
        if not self.closed_by_reader:
            try:
                self._stream.write(text)
            except BrokenPipeError:
                self._gone()
        return len(text)

    def flush(self) -> None:
        if not self.closed_by_reader:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._gone()

    def _gone(self) -> None:
        self.closed_by_reader = True
        # the interpreter flushes sys.__stdout__ at exit: point its descriptor at devnull
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._stream.fileno())
            os.close(devnull)
        except (OSError, ValueError, io.UnsupportedOperation):
            pass

    def isatty(self) -> bool:
        return self._stream.isatty()

    @property
    def encoding(self) -> str:
        return getattr(self._stream, "encoding", "utf-8")


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 1 internal failure, 2 user error)."""
    stdout = sys.stdout
    if not isinstance(stdout, _PipeSafeStdout) and hasattr(stdout, "fileno"):
        sys.stdout = _PipeSafeStdout(stdout)
    try:
        return _run(argv)
    finally:
        if isinstance(sys.stdout, _PipeSafeStdout) and sys.stdout is not stdout:
            sys.stdout.flush()
            sys.stdout = stdout


def _run(argv: list[str] | None) -> int:
    try:
        cli.main(args=argv, prog_name="hystcomp", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return int(exc.exit_code)
    except click.Abort:
        click.echo("Aborted.", err=True)
        return 1
    except click.ClickException as exc:
        click.echo(f"hystcomp: error: {exc.format_message()}", err=True)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
