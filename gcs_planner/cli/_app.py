"""The Typer application and the shared error handling every command uses."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from gcs_planner.errors import GcsPlannerError, InputError, LinkError, ScenarioError

app = typer.Typer(
    name="gcs-plan",
    help="Plan robust multi-UAV relief deliveries and put them on the vehicles over MAVLink.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


def say(message: str, *, err: bool = False) -> None:
    """Print one message (rich markup allowed; escape what it quotes with ``escape``).

    Messages are never hard-wrapped: rich would break them at the terminal width, or at 80 columns
    when the stream is a pipe, splitting a path across lines in a log or for grep. A terminal still
    folds a long line on screen by itself. Tables keep fitting the width; only messages come here.
    """
    (err_console if err else console).print(message, highlight=False, soft_wrap=True)


@contextmanager
def cli_errors() -> Iterator[None]:
    """Map the project's error tree to messages and exit codes (2 bad input, 1 failure)."""
    try:
        yield
    except (ScenarioError, InputError) as exc:
        say(f"[bold red]error:[/] {escape(str(exc))}", err=True)
        raise typer.Exit(EXIT_BAD_INPUT) from None
    except LinkError as exc:
        say(f"[bold red]link error:[/] {escape(str(exc))}", err=True)
        raise typer.Exit(EXIT_FAILED) from None
    except GcsPlannerError as exc:
        say(f"[bold red]error:[/] {escape(str(exc))}", err=True)
        raise typer.Exit(EXIT_FAILED) from None


@contextmanager
def fraction_bar(label: str, *, disable: bool = False) -> Iterator[Callable[[float, str], None]]:
    """A transient progress bar on stderr, fed by the library's ``progress(fraction, message)`` callbacks."""
    columns = (TextColumn(label), BarColumn(), TextColumn("{task.percentage:>5.1f} %"), TimeRemainingColumn())
    with Progress(*columns, console=err_console, transient=True, disable=disable) as bar:
        task = bar.add_task(label, total=1.0)
        yield lambda fraction, _message: bar.update(task, completed=fraction)


def print_json(obj: Any) -> None:
    """Machine-readable output: plain JSON on stdout, nothing else."""
    sys.stdout.write(json.dumps(obj, indent=2, allow_nan=False, default=_json_default) + "\n")


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


MARGIN_METHOD_HELP = "margin method: exact | chebyshev | grid-sdp | independent | wasserstein | any registered one"
# the one flag for the margin method on every command; older spellings stay as hidden aliases
MarginMethodOpt = Annotated[str | None, typer.Option("--margin-method", help=f"{MARGIN_METHOD_HELP} [default: exact]")]


def margin_method_from(margin_method: str | None, alias: str | None, alias_flag: str) -> str:
    """The margin method from ``--margin-method`` or its older spelling ``alias_flag`` (default exact)."""
    if margin_method is not None and alias is not None and margin_method != alias:
        raise InputError(
            f"--margin-method {margin_method!r} and {alias_flag} {alias!r} name different margin methods; "
            "give --margin-method alone"
        )
    return margin_method or alias or "exact"


def parse_float_list(text: str | None, what: str) -> list[float] | None:
    if text is None:
        return None
    try:
        return [float(t) for t in text.replace(" ", "").split(",") if t]
    except ValueError:
        raise InputError(f"{what} must be comma-separated numbers, got {text!r}") from None


def parse_key_values(items: list[str] | None, flag: str) -> dict[str, Any]:
    """``KEY=VALUE`` options (values read as JSON where they parse, else kept as text)."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise InputError(f"{flag} takes KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


Command = Callable[..., Any]
