"""The output folder of a run: checked before anything starts, created (or cleared)
just before the first file is written.

A run writes into a folder of its own. A folder that already holds files is refused,
so two runs never mix (an old mavlink.tlog would be counted in the new summary);
`--overwrite` (`RunOptions.overwrite`) clears it first, but only when it looks like a
run folder (it holds a run's `scenario.json` or `summary.json`) and holds nothing a run
never writes (scenario or spacecraft `.toml` files, a `.git` folder). Clearing removes
the folder's entries one by one and never follows a symbolic link out of it.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

# files every run writes first (bench.run.runner): their presence makes a folder a run's
RUN_MARKERS = ("scenario.json", "summary.json")
# what no run writes: a folder holding one of these is someone's work, never cleared
_FOREIGN_SUFFIXES = (".toml", ".py")
_FOREIGN_NAMES = (".git",)


class OutDirError(ValueError):
    """An output folder a run cannot use; raised before any file is written."""


def _label(out: Path) -> str:
    return f"--out {str(out)!r}"


def check_out_dir(out_dir: Path | str, overwrite: bool = False) -> None:
    """Refuse an output folder a run cannot use, without writing anything."""
    text = str(out_dir)
    if text.strip() == "":
        raise OutDirError("--out '': an empty path is no folder — give a folder, e.g. --out runs/mine, or leave "
                          "--out out for runs/<run.name>")
    if "\x00" in text:
        raise OutDirError(f"{_label(Path(text.replace(chr(0), '?')))}: a path cannot hold a NUL character")
    out = Path(out_dir)
    try:
        exists, is_dir = out.exists(), out.is_dir()
    except OSError as err:  # a name too long for the file system
        raise OutDirError(f"{_label(out)}: {err.strerror} — choose a shorter path") from None
    if exists and not is_dir:
        raise OutDirError(f"{_label(out)} is a file, not a folder — give a folder for the run's outputs")
    if exists:
        entries = sorted(p.name for p in out.iterdir())
        if entries:
            _check_clearable(out, entries, overwrite)
        if not os.access(out, os.W_OK | os.X_OK):
            raise OutDirError(f"{_label(out)}: the folder is not writable — choose a folder you can write")
        return
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutDirError(f"{_label(out)}: {parent} is a file, so no folder can be made under it — "
                          "choose another path")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutDirError(f"{_label(out)}: cannot create it, {parent} is not writable — "
                          "choose a folder you can write")


def _check_clearable(out: Path, entries: list[str], overwrite: bool) -> None:
    shown = ", ".join(entries[:5]) + (", ..." if len(entries) > 5 else "")
    is_run = any(name in entries for name in RUN_MARKERS)
    if not overwrite:
        what = "a previous run's outputs" if is_run else "files"
        raise OutDirError(f"{_label(out)} already holds {what} ({shown}) — choose a new or empty folder, or pass "
                          "--overwrite to clear it first" + ("" if is_run else " (only a run folder can be cleared)"))
    if not is_run:
        raise OutDirError(f"{_label(out)} is not empty and is not a run folder (no {' or '.join(RUN_MARKERS)}; it "
                          f"holds {shown}) — --overwrite clears only a previous run's folder; choose a new or empty "
                          "folder")
    foreign = [n for n in entries if n.endswith(_FOREIGN_SUFFIXES) or n in _FOREIGN_NAMES]
    if foreign:
        raise OutDirError(f"{_label(out)} holds {', '.join(foreign[:5])}, which no run writes — move "
                          f"{'it' if len(foreign) == 1 else 'them'} out before --overwrite clears the folder")


def prepare_out_dir(out_dir: Path | str, overwrite: bool = False) -> Path:
    """Check the folder, clear it when `overwrite` allows, create it; return it."""
    check_out_dir(out_dir, overwrite)
    out = Path(out_dir)
    try:
        if out.is_dir():
            for entry in out.iterdir():
                if entry.is_dir() and not entry.is_symlink():
                    shutil.rmtree(entry)
                else:
                    entry.unlink()
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutDirError(f"{_label(out)}: {err.strerror or err} — choose a folder you can write") from None
    return out
