"""The `modelac` command line: thin typer commands over the pipeline functions.

Errors: a usage or input error prints one line on stderr and exits 2; a robot fault exits 3;
SIGTERM and Ctrl-C unwind normally (robots stop, logs flush) and exit 143 and 130; a traceback only
with --debug (anywhere on the command line) or MODELAC_DEBUG=1.
"""

from __future__ import annotations

import os

# One BLAS thread unless the user asks for more (before numpy loads): modelac's matrix products are
# tall and thin (observations x points, S x S with S small); OpenBLAS threads gain nothing on them
# and, on a busy machine, spin-wait so that fit-model's quantiser ran 5-10x slower.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import logging  # noqa: E402
import re
import signal
import sys
from typing import Optional

import typer

from modelac_cli.cli import check_robot as _check_robot  # noqa: F401  (registers the command)
from modelac_cli.cli import collect as _collect  # noqa: F401
from modelac_cli.cli import emulate as _emulate  # noqa: F401
from modelac_cli.cli import experiment as _experiment  # noqa: F401
from modelac_cli.cli import inspect as _inspect  # noqa: F401
from modelac_cli.cli import interop as _interop  # noqa: F401
from modelac_cli.cli import lab as _lab  # noqa: F401
from modelac_cli.cli import learning as _learning  # noqa: F401
from modelac_cli.cli import plot as _plot  # noqa: F401
from modelac_cli.cli import reuse as _reuse  # noqa: F401
from modelac_cli.cli import show as _show  # noqa: F401
from modelac_cli.cli import split as _split  # noqa: F401
from modelac_cli.cli.app import app
from modelac_cli.cli.options import install_option_rules
from modelac_cli import __version__
from modelac_cli.errors import InputError, RobotFault


@app.command()
def version() -> None:
    """Print the modelac version."""
    typer.echo(__version__)


PIPELINE_ORDER = ("collect", "fit-model", "split", "plan", "train", "reuse", "evaluate", "inspect", "show", "plot", "experiment",
                  "emulate", "version")
"""`modelac --help` lists the commands in the order a pipeline runs them (then export, import, lab)."""


def _name(info) -> str:
    return info.name or info.callback.__name__.replace("_", "-")


app.registered_commands.sort(key=lambda info: PIPELINE_ORDER.index(_name(info)) if _name(info) in PIPELINE_ORDER else len(PIPELINE_ORDER))


class Terminated(Exception):
    """SIGTERM arrived: unwind like Ctrl-C so that robots stop and logs flush."""


def _on_sigterm(signum, frame):
    raise Terminated()


_NOT_A_CHOICE = re.compile(r"Invalid value for '(?P<option>[^']+)': (?:Value error, )?'(?P<value>.*)' is not one of (?P<choices>.*?)\.?$")


def _fail(message: str, code: int) -> None:
    first = " ".join(str(message).split()) or "error"
    choice = _NOT_A_CHOICE.match(first)
    if choice:  # the same words as the pipeline's own checks
        names = ", ".join(c.strip(" '") for c in choice["choices"].split(","))
        first = f"{choice['option']} must be one of {names}, got '{choice['value']}'"
    sys.stderr.write(f"modelac: error: {first}\n")
    sys.stderr.flush()
    sys.exit(code)


def main(argv: Optional[list[str]] = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args or os.environ.get("MODELAC_DEBUG") == "1"
    args = [a for a in args if a != "--debug"]
    if "--quiet" in args[1:]:  # after the command name too, like --debug (the root option takes it first)
        from modelac_cli.cli import render

        render.set_quiet(True)
        args = args[:1] + [a for a in args[1:] if a != "--quiet"]
    sys.argv = [sys.argv[0], *args]
    level = os.environ.get("MODELAC_LOG_LEVEL")
    if level:
        logging.basicConfig(level=level.upper(), stream=sys.stderr, format="%(name)s: %(message)s")
    signal.signal(signal.SIGTERM, _on_sigterm)
    # Ctrl-C must stop a robot even when the shell started us with SIGINT ignored (a background
    # job of a non-interactive shell inherits SIG_IGN, and Python then keeps it).
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        command = typer.main.get_command(app)
        install_option_rules(command)
        result = command.main(args=args, prog_name="modelac", standalone_mode=False)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        _fail("interrupted", 130)
    except typer.TyperException as exc:
        if debug:
            raise
        _fail(exc.format_message(), 2)
    except InputError as exc:
        if debug:
            raise
        _fail(str(exc), exc.exit_code)
    except RobotFault as exc:
        if debug:
            raise
        _fail(f"robot fault: {exc}", exc.exit_code)
    except KeyboardInterrupt:
        _fail("interrupted", 130)
    except Terminated:
        _fail("terminated", 143)
    if isinstance(result, int) and result:
        sys.exit(result)


if __name__ == "__main__":
    main()
