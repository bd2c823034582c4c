"""Entry point and error handling of the ``hystcomp`` command."""

from __future__ import annotations

import sys

import click

from .._version import __version__
from ..errors import HystcompError
from .demo import demo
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
    """Model and compensate hysteresis in smart-material actuators."""


cli.add_command(demo)
cli.add_command(export)
cli.add_command(identify)
cli.add_command(reproduce)
cli.add_command(simulate)
cli.add_command(sweep)
cli.add_command(tune)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 1 internal failure, 2 user error)."""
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
