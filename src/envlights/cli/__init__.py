"""The ``envlights`` command line: one module per sub-command, each with ``add_parser(sub)``.

Bad input gets one line, ``envlights: error: <file or value>: <what is wrong>``, and exit status 2 (argparse's
own errors too, without the usage text); SIGINT / SIGTERM get ``envlights: interrupted`` and status 130 / 143.
When the program runs (``envlights``, ``python -m envlights``, ``python -m envlights.cli``) the package's first
lines install the signal handlers (:mod:`envlights.io._signals`), before numpy and the rest are imported.
"""
from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
import os
import sys

from ..errors import EnvlightsError, EnvlightsWarning
from ..io import closing, install_handlers, is_program, remove_temporaries, restore_handlers
from ._commands import HELP, MODULES, command_of
from ._common import EPILOG
from ._progress import BarSafeStream, Steps, add_output_options, quiet, verbosity


def _print_stderr(text: str) -> None:
    print(text, file=sys.stderr)


def _warning_to_stderr(message, category, filename, lineno, file=None, line=None, verbose=False,
                       write=_print_stderr):
    """envlights' warnings as one line each; other libraries' warnings only with -v or ENVLIGHTS_DEBUG=1.

    ``write`` prints the line (a command's :meth:`~envlights.cli._progress.Steps.write`, so a warning does not
    break its progress bar)."""
    if issubclass(category, EnvlightsWarning):
        write(f"envlights: warning: {' '.join(str(message).split())}")
    elif verbose or os.environ.get("ENVLIGHTS_DEBUG"):
        write(f"envlights: warning: {category.__name__}: {message} ({filename}:{lineno})")


def _interrupted(exc: KeyboardInterrupt) -> int:
    try:
        print("envlights: interrupted", file=sys.stderr)
    except Exception:   # noqa: BLE001 -- stderr gone: the status still says it
        pass
    return getattr(exc, "status", 130)


#: The sub-commands, in the order ``envlights --help`` lists them (each registered by ``envlights.cli.<module>``).
COMMANDS = tuple(MODULES)


class _HelpFormatter(argparse.HelpFormatter):
    """argparse's help layout at the terminal's width, found without ``shutil`` (argparse imports it, with zlib,
    bz2 and lzma, for ``shutil.get_terminal_size``): ``$COLUMNS``, else the terminal of stdout, else 80 columns,
    as ``shutil.get_terminal_size`` finds it."""

    def __init__(self, prog, indent_increment=2, max_help_position=24, width=None):
        if width is None:
            try:
                columns = int(os.environ.get("COLUMNS", 0))
            except ValueError:
                columns = 0
            if columns <= 0:
                try:
                    columns = os.get_terminal_size(sys.__stdout__.fileno()).columns
                except (AttributeError, ValueError, OSError):
                    columns = 0
            width = (columns or 80) - 2
        super().__init__(prog, indent_increment, max_help_position, width)


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser whose errors are one line, ``envlights: error: <message>``, exit status 2 (no usage).

    Every parser of the command line is one (argparse makes sub-command parsers of their parent's class), so each
    gets ``-q``, ``-v`` and ``--progress`` here (:mod:`envlights.cli._progress`).
    """

    def __init__(self, *a, **kw):
        kw.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*a, **kw)
        if self.add_help:
            add_output_options(self)

    def error(self, message):
        raise EnvlightsError(" ".join(str(message).split()))


class _Version(argparse.Action):
    """``--version``: the installed version, looked up only when asked (importlib.metadata costs 0.1 s)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show the version and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from .. import __version__

        print(f"envlights {__version__}")
        parser.exit()


def build_parser(argv=None) -> argparse.ArgumentParser:
    """The argument parser of ``envlights`` and its sub-commands (imports none of the library's numerics).

    ``argv`` None: every command's full parser. Otherwise only the command ``argv`` names gets its full parser
    (its module is imported); the others are their name and help line (``envlights --help`` lists them from
    :data:`envlights.cli._commands.HELP`), so ``envlights CMD ...`` imports no other command's module.
    """
    p = ArgumentParser(
        prog="envlights",
        description="Turn captured HDR lighting (environment maps) into directional light sources.",
        epilog=EPILOG)
    p.add_argument("--version", action=_Version)
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    wanted = None if argv is None else command_of(argv)
    done = set()
    for name, module in MODULES.items():
        if name in done:
            continue
        if argv is None or module == MODULES.get(wanted):
            importlib.import_module(f"{__name__}.{module}").add_parser(sub)
            done.update(n for n, m in MODULES.items() if m == module)
        else:
            sub.add_parser(name, help=HELP[name])
    return p


def _run(argv) -> int:
    import warnings

    with warnings.catch_warnings():
        warnings.showwarning = _warning_to_stderr
        argv = list(sys.argv[1:] if argv is None else argv)
        parser = build_parser(argv)
        args = parser.parse_args(argv)          # --help and bad options end here, before numpy is imported
        args.argv = argv
        if args.command is None:
            parser.print_help()
            return 0
        import numpy as np

        args.steps = Steps(args, " ".join(["envlights", args.command] + ([args.bench] if getattr(
            args, "bench", None) else [])))
        warnings.showwarning = functools.partial(_warning_to_stderr, verbose=verbosity(args) > 0,
                                                 write=args.steps.write)
        ok = False
        try:
            with np.errstate(all="ignore"), contextlib.ExitStack() as stack:
                if quiet(args) and not getattr(args, "results_on_stdout", False):
                    stack.enter_context(contextlib.redirect_stdout(stack.enter_context(open(os.devnull, "w"))))
                elif args.steps.enabled:            # bars on: a printed line goes round them
                    safe = BarSafeStream(sys.stdout)
                    stack.callback(safe.flush)
                    stack.enter_context(contextlib.redirect_stdout(safe))
                status = args.func(args)
            ok = True
            return status
        finally:
            args.steps.close(ok=ok)


def main(argv=None) -> int:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    previous = install_handlers()
    try:
        return _run(argv)
    except EnvlightsError as exc:
        print(f"envlights: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        return _interrupted(exc)
    except SystemExit as exc:           # --help, --version
        return exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 2
    except BrokenPipeError:             # the reader of stdout went away (``| head``): nothing more to say
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 1
    except MemoryError:
        print("envlights: error: out of memory (try a smaller map or fewer lights)", file=sys.stderr)
        return 2
    except OSError as exc:              # an operating-system refusal the command did not foresee
        name = exc.filename if exc.filename is not None else "envlights"
        print(f"envlights: error: {name}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: say so in one line; ENVLIGHTS_DEBUG=1 shows the traceback
        if os.environ.get("ENVLIGHTS_DEBUG"):
            raise
        text = " ".join(str(exc).split())
        print(f"envlights: internal error: {type(exc).__name__}: {text} (set ENVLIGHTS_DEBUG=1 for the traceback)",
              file=sys.stderr)
        return 1
    finally:
        remove_temporaries()            # none should be left; this makes sure
        if is_program():
            closing()
        else:
            restore_handlers(previous)
