"""The `proact` command."""

from __future__ import annotations

import typer

app = typer.Typer(help="proact: proactive, safe human-robot co-assembly.", no_args_is_help=True)


@app.command()
def version() -> None:
    """Print the proact version."""
    from proact import __version__

    typer.echo(__version__)


if __name__ == "__main__":  # pragma: no cover
    app()
