"""Reading YAML input files (calibrations, pipelines, suites) with one-line errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rimproc.errors import input_error

__all__ = ["load_yaml_file"]


def load_yaml_file(path: str | Path, what: str) -> Any:
    """Parse a YAML file.

    Parameters
    ----------
    path : path-like
    what : str
        What the file is ("calibration", "pipeline", "suite"), used in the messages.

    Returns
    -------
    object
        The parsed document (the caller checks its shape).

    Raises
    ------
    InputError
        One line naming the file: missing, not text, unreadable, or not valid YAML.
    """
    import yaml

    path = Path(path)
    if not path.is_file():
        raise input_error(path, f"no such {what} file")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise input_error(path, "not a text file") from None
    except OSError as exc:
        raise input_error(path, f"cannot read {what} file ({exc.strerror or exc})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise input_error(path, f"not valid YAML ({str(exc).splitlines()[0]})") from None
