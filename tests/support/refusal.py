"""What every refused input must look like: exit 2, one line naming the file and the problem, nothing left over."""

from __future__ import annotations

import hashlib
from pathlib import Path


def digests(*paths) -> dict[str, str]:
    """SHA-256 of every file under ``paths`` (files or folders), by path."""
    out = {}
    for p in map(Path, paths):
        files = [p] if p.is_file() else sorted(f for f in p.rglob("*") if f.is_file()) if p.is_dir() else []
        for f in files:
            out[str(f)] = hashlib.sha256(f.read_bytes()).hexdigest()
    return out


def listing(folder) -> list[str]:
    """Every name under ``folder`` (hidden ones too), relative, sorted."""
    folder = Path(folder)
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() else []


def assert_refused(main, argv, capsys, *, names, problem: str, inputs=(), output=None, folder=None) -> str:
    """Run ``main(argv)`` and check the refusal; returns the stderr line.

    ``names``: a path the line must name; ``problem``: a fragment it must hold (case-insensitive);
    ``inputs``: files that must stay byte-identical; ``output``: a path that must not appear;
    ``folder``: a folder whose listing must not change (no temporary files left).
    """
    before = digests(*inputs)
    listed = listing(folder) if folder is not None else None
    existed = output is not None and Path(output).exists()
    capsys.readouterr()
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert str(names) in lines[0], (names, lines[0])
    assert problem.lower() in lines[0].lower(), (problem, lines[0])
    assert digests(*inputs) == before, "an input changed"
    if output is not None and not existed:
        assert not Path(output).exists(), f"{output} was written"
    if folder is not None:
        assert listing(folder) == listed, "files were left behind"
    return lines[0]
