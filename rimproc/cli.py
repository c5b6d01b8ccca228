"""rimproc -- batch processing of time-of-flight range-imaging recordings.

Usage: rimproc COMMAND [options]   (rimproc COMMAND --help for each command)

Exit codes: 0 success, 2 bad usage or bad input (one line on stderr),
1 internal failure.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import sys

from rimproc.errors import InputError

#: name -> (module with add_arguments/run, one-line help). Only commands that
#: work are listed; each module imports heavy libraries inside ``run`` only.
COMMANDS: dict[str, tuple[str, str]] = {
    "info": ("rimproc.commands.info", "summarise a recording (sensor, size, frames, datasets, truth)"),
    "decode": ("rimproc.commands.decode", "decode raw taps to distance, amplitude and intensity"),
    "calibrate": ("rimproc.commands.calibrate", "calibration stages: geometry (bundle adjustment), distance, warmup"),
    "correct": ("rimproc.commands.correct", "apply a distance calibration (warm-up, cyclic, FPN, reflectivity)"),
    "track": ("rimproc.commands.track", "detect and track people (threshold filter or Condensation), 3D trajectories"),
    "score": ("rimproc.commands.score", "score tracks or a calibration against ground truth (tracking, distance, warmup, geometry)"),
    "export": ("rimproc.commands.export", "export intrinsics as OpenCV FileStorage or ROS camera_info YAML"),
    "import": ("rimproc.commands.import_", "import a ROS bag, Azure Kinect MKV, image folder or NumPy file"),
    "batch": ("rimproc.commands.batch", "run a pipeline of stages over many inputs, resumable, local or on Dask"),
}


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line and exit code 2."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: {message}\n")


def build_parser(commands: dict[str, tuple[str, str]] = COMMANDS, prog: str = "rimproc",
                 description: str = __doc__) -> argparse.ArgumentParser:
    """Build the argument parser of a command registry (imports each command module)."""
    parser = _Parser(prog=prog, description=description,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=_version(prog))
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    add_command_parsers(sub, commands, "_run")
    return parser


def add_command_parsers(sub, commands: dict[str, tuple[str, str]], run_attr: str) -> None:
    """Add one parser per registry entry to the sub-parsers ``sub``.

    Each module's docstring is its description; its ``add_arguments`` fills the
    parser and its ``run`` is stored in the parsed namespace as ``run_attr``.
    """
    for name, (module_name, help_text) in commands.items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=help_text, description=module.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(**{run_attr: module.run})


def _version(prog: str) -> str:
    from rimproc import __version__
    return f"{prog} {__version__}"


def run_cli(argv: list[str] | None, parser: argparse.ArgumentParser) -> int:
    """Parse ``argv`` and run the chosen command, mapping exceptions to exit codes."""
    args = parser.parse_args(argv)
    _terminate_as_interrupt()
    try:
        return int(args._run(args) or 0)
    except InputError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception as exc:  # internal failure: say so briefly, keep the traceback for debugging
        if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
            # a full disk is bad circumstance, not an internal failure (writers remove their temporary files)
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"{parser.prog}: error: {where}cannot write: {os.strerror(exc.errno)}", file=sys.stderr)
            return 2
        import traceback
        traceback.print_exc()
        print(f"{parser.prog}: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1


def _terminate_as_interrupt() -> None:
    """SIGTERM stops a command like Ctrl-C: temporary files are removed and worker processes stopped."""
    import signal
    import threading

    def interrupt(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    if threading.current_thread() is threading.main_thread() and \
            signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, None):
        signal.signal(signal.SIGTERM, interrupt)


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point of ``rimproc``."""
    return run_cli(argv, build_parser())


if __name__ == "__main__":
    sys.exit(main())
