"""The ``pidgym`` command line (also ``python -m pidgym``).

Sub-commands are thin. A plant's ``evaluate``/``reproduce`` hooks live in its own package, in
the module its catalogue names in ``COMMANDS`` (:func:`pidgym.registry.catalogue_entries`), which
defines ``add_evaluate_arguments``/``run_evaluate`` and ``add_reproduce_arguments``/
``run_reproduce``; when it names a shipped campaign in ``TUNING_CAMPAIGN``, ``pidgym reproduce
PLANT --tune`` runs that campaign after the reproduction (:mod:`pidgym.commands.tuning_hook`).
Other commands (``tune``, ``campaign``, ``report``, ``train-rl``, ``compare-rl``, ``export``)
live in their own modules under ``pidgym.commands``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from pidgym._version import __version__
from pidgym.errors import PidgymError
from pidgym.registry import catalogue_mapping

#: Extra top-level commands: name -> module under pidgym.commands defining add_arguments/run.
EXTRA_COMMANDS = {
    "tune": "tune",
    "campaign": "campaign",
    "report": "report",
    "train-rl": "train_rl",
    "compare-rl": "compare_rl",
    "export": "export",
}


def plant_commands() -> dict[str, str]:
    """Plant name -> module of its ``evaluate``/``reproduce`` hooks (the catalogues'
    ``COMMANDS``)."""
    return catalogue_mapping("COMMANDS")


def _reproduce_runner(module):
    """``run_reproduce`` of a plant, then its tuning study when ``--tune`` is given."""

    def run(args: argparse.Namespace) -> int:
        paper_rows = module.run_reproduce(args)
        if getattr(args, "tune", False):
            from pidgym.commands.tuning_hook import run_tuning

            run_tuning(module.TUNING_CAMPAIGN, args.out, args, paper_rows or {})
        return 0

    return run


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (plant sub-commands are loaded lazily per plant)."""
    parser = argparse.ArgumentParser(
        prog="pidgym",
        description="Tune, evaluate, reproduce and export PID-type controllers of any "
        "registered plant.",
    )
    parser.add_argument("--version", action="version", version=f"pidgym {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the full traceback of an error (any position)"
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for verb, help_text in (
        (
            "evaluate",
            "simulate one gain set and print its metrics (PLANT: a plant with its own flags, "
            "or any registered problem: pidgym evaluate PROBLEM --gains k=v,… "
            "[--problem-option k=v])",
        ),
        ("reproduce", "reproduce a paper's comparison tables and figures"),
    ):
        p = sub.add_parser(verb, help=help_text)
        plant_sub = p.add_subparsers(dest="plant", required=True, metavar="PLANT")
        for plant, module_name in sorted(plant_commands().items()):
            module = importlib.import_module(module_name)
            pp = plant_sub.add_parser(plant, help=f"{verb} on the {plant} plant")
            getattr(module, f"add_{verb}_arguments")(pp)
            if verb == "reproduce":
                if getattr(module, "TUNING_CAMPAIGN", None):
                    from pidgym.commands.tuning_hook import add_tune_arguments

                    add_tune_arguments(pp)
                pp.set_defaults(_run=_reproduce_runner(module))
            else:
                pp.set_defaults(_run=module.run_evaluate)
    for name, module_name in EXTRA_COMMANDS.items():
        try:
            module = importlib.import_module(f"pidgym.commands.{module_name}")
        except ImportError as exc:
            if exc.name and exc.name.startswith("pidgym"):
                continue
            raise
        p = sub.add_parser(name, help=(module.__doc__ or "").strip().splitlines()[0])
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def _generic_evaluate(argv: list[str]):
    """``pidgym evaluate PROBLEM …`` for a registered problem other than the plant aliases."""
    if len(argv) >= 2 and argv[0] == "evaluate" and argv[1] not in plant_commands():
        if not argv[1].startswith("-"):
            from pidgym.commands.evaluate import run_generic

            return lambda: run_generic(argv[1], argv[2:])
    return None


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _os_message(exc: OSError) -> str:
    if exc.strerror and exc.filename:
        extra = f" -> {exc.filename2}" if exc.filename2 else ""
        return f"{exc.strerror}: {exc.filename}{extra}"
    return str(exc) or type(exc).__name__


def error_exit(exc: BaseException) -> tuple[int, str]:
    """``(exit code, one-line message)`` of an exception that ends a command.

    Exit code 2 means a usage error (a bad flag, value, name or input file); 1 a runtime
    failure (the disk, the memory, a busy folder, a crashed run); 130 an interruption.
    Anything not recognised is an internal error (1), with a hint to ``--debug``.
    """
    try:  # gymnasium errors: an unknown env id is a usage error
        from gymnasium import error as gym_error

        gym_types: tuple[type[BaseException], ...] = (gym_error.Error,)
    except ImportError:  # pragma: no cover
        gym_types = ()
    if isinstance(exc, KeyboardInterrupt):
        return 130, "interrupted"
    if isinstance(exc, PidgymError):
        usage = isinstance(exc, ValueError | KeyError | TypeError)
        return (2 if usage else 1), _one_line(str(exc))
    if gym_types and isinstance(exc, gym_types):
        return 2, _one_line(str(exc))
    if isinstance(exc, MemoryError):  # incl. numpy's _ArrayMemoryError
        detail = _one_line(str(exc))
        return 1, "out of memory" + (f" ({detail})" if detail else "") + "; use a smaller problem"
    if isinstance(exc, OverflowError):
        return 2, f"a number is too large: {_one_line(str(exc))}"
    if isinstance(exc, FileNotFoundError | NotADirectoryError):
        return 2, _one_line(_os_message(exc))
    if isinstance(exc, OSError):
        return 1, _one_line(_os_message(exc))
    if isinstance(exc, ValueError):
        return 2, _one_line(str(exc))
    return 1, (
        f"internal error: {type(exc).__name__}: {_one_line(str(exc))} "
        "(run with --debug for the traceback and please report it)"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pidgym`` console script; returns the process exit code.

    ``--debug`` (anywhere on the line) shows the full traceback instead of the one-line
    message of :func:`error_exit`.
    """
    args_list = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args_list
    args_list = [a for a in args_list if a != "--debug"]
    generic = _generic_evaluate(args_list)
    try:
        if generic is not None:
            args = argparse.Namespace(
                command="evaluate", plant=args_list[1], _run=lambda _a: generic()
            )
        else:
            args = build_parser().parse_args(args_list)
    except SystemExit as exc:  # argparse: usage error (2) or --help/--version (0)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    command = " ".join(filter(None, [args.command, getattr(args, "plant", None)]))
    try:
        return int(args._run(args) or 0)
    except BaseException as exc:  # noqa: BLE001 - the one top-level handler
        if debug or isinstance(exc, SystemExit | GeneratorExit):
            raise
        code, message = error_exit(exc)
        print(f"pidgym {command}: error: {message}", file=sys.stderr)
        return code


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
