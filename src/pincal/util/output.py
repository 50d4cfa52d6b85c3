"""Outputs that appear complete or not at all, and never take the place of what pincal did not write.

One mechanism for every file and folder pincal writes (the commands' ``--out``, ``--truth``,
``--write-joints``, ``--program-out``, ``--html``; :func:`pincal.write_outputs`), in four steps:

- **Claimed at the start.** :func:`claim_outputs` checks each output before any work
  (:mod:`pincal.util.output_checks`): not an input, not holding one, not the current folder or
  one of its parents, the home folder or the root, not a symbolic link; an existing folder is
  replaced only with ``force`` and only if it holds a pincal result and nothing else (its marker,
  :mod:`pincal.util.marker`: a file added or edited since is named and refused), an existing file
  only with ``force``. It makes the missing parent folders (removed again if nothing is written)
  and takes the output's lock (:mod:`pincal.util.locks`, ``.NAME.pincal-lock`` beside it): a
  second run into the same path is refused at once, naming the first; the lock of a dead process
  does not block. :func:`reserve_space` checks the free space and the file size limit against
  what the command will write, before it computes.
- **Staged beside.** A folder is built in ``.NAME.pincal-PID.new`` (its marker written last), a
  file in ``.NAME.pincal-PID.tmp``, in the output's own folder. Under a claim nothing moves into
  place before :func:`commit_outputs` (the command's end): a failed or interrupted command leaves
  nothing, whatever it had written.
- **Moved into place by renames** that replace nothing which appeared meanwhile; a replaced
  folder takes two renames, the old one aside to ``.NAME.pincal-PID.old`` first
  (:mod:`pincal.util.renames`).
- **Recovered at the next start**, under the lock: what a killed run left beside the output is
  removed, or put back (an old result whose replacement never took its place), or named for the
  user when pincal cannot tell (:func:`pincal.util.renames.recover`).

Folders and files get the permissions of an ordinary ``mkdir`` or ``open`` (``0o777`` or
``0o666`` less the umask), not the owner-only ones of a temporary folder. Outside any claim,
:func:`atomic_file` keeps its plain meaning (a temporary file renamed over ``path``) for the
writers that fill a staging folder or are called from Python.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from ..errors import OutputBusyError, OutputExistsError, OutputRefusedError
from .locks import LockBusy, LockFile, acquire_lock, release_lock
from .marker import write_marker
from .output_checks import (
    FILE,
    FOLDER,
    Output,
    check_apart,
    check_existing,
    check_writable,
    link_words,
    missing_parents,
    reserve_space,
    what_would_be_lost,
)
from .renames import output_path as _unstaged
from .renames import recover, remove, rename_noreplace, sibling, swap

__all__ = [
    "FILE", "FOLDER", "Output", "atomic_file", "check_writable", "claim_outputs", "commit_outputs",
    "committed", "current_umask", "output_path", "reserve_space", "staged_directory",
]


@dataclass(frozen=True)
class _Claim:
    """One output claimed by this process: checked, locked, its leftovers resolved."""

    output: Output
    path: Path                 # absolute
    force: bool
    empty_ok: bool             # an existing empty folder may be replaced without ``force``
    command: str               # written in the marker and the lock
    lock: LockFile
    created: tuple[Path, ...]  # parent folders made for it, outermost first


_CLAIMS: dict[Path, _Claim] = {}   # this process's claimed outputs, by absolute path
_STAGING: dict[Path, Path] = {}    # this process's staging folders and files -> their output
_PENDING: dict[Path, Path] = {}    # output -> its complete staging, waiting for commit_outputs
_COMMITTED: list[Path] = []        # claimed outputs already moved into place
_GIVEN: dict[Path, Path] = {}      # every staging of this process -> its output as the caller named it


def current_umask() -> int:
    """The process's file mode creation mask (e.g. ``0o022``).

    POSIX reads it only by setting it: it is set and restored at once, to
    ``0o077`` meanwhile, so a file another thread creates in that instant is
    private, never more open than intended.
    """
    mask = os.umask(0o077)
    os.umask(mask)
    return mask


def output_path(path: str | Path) -> str:
    """``path`` as a message shows it: inside a staging folder or file of this process, the
    output as its caller named it (``.out.pincal-12.new/dh.csv`` -> ``out/dh.csv``)."""
    absolute = _absolute(path)
    for staged, given in _GIVEN.items():
        if absolute == staged or staged in absolute.parents:
            return str(given / absolute.relative_to(staged))
    return _unstaged(path)


def _absolute(path: str | Path) -> Path:
    return Path(os.path.abspath(path))


def _claim(output: Output, path: Path, force: bool, empty_ok: bool, inputs: Sequence, command: str) -> _Claim:
    """Check ``output`` at ``path``, make its parents, take its lock, resolve its leftovers."""
    if path in _CLAIMS or any(s == path or s in path.parents for s in _STAGING):
        raise OutputRefusedError(output.path, "is already being written by this process")
    lost = what_would_be_lost(path, inputs)
    if lost is not None:
        raise OutputRefusedError(output.path, f"{lost}: writing there would lose it; "
                                 f"choose another {output.option or 'path'}")
    if os.path.islink(path):
        raise OutputRefusedError(output.path, link_words(path))
    created: list[Path] = []
    try:
        for folder in missing_parents(path, output.path):
            os.mkdir(folder)
            created.append(folder)
        lock = acquire_lock(path.with_name(f".{path.name}.pincal-lock"), command)
    except LockBusy as exc:
        _remove_created(created)
        raise OutputBusyError(output.path, exc.holder) from None
    except OSError as exc:
        _remove_created(created)
        where = exc.filename if exc.filename and not str(exc.filename).endswith("pincal-lock") else path.parent
        raise OutputRefusedError(output.path, f"cannot write in {where}: {exc.strerror}") from None
    claim = _Claim(output, path, force, empty_ok, command, lock, tuple(created))
    try:
        recover(path, output.path, _STAGING)
        check_existing(output, path, force, empty_ok)
    except BaseException:
        _release(claim)
        raise
    _CLAIMS[path] = claim
    return claim


def _remove_created(created: Sequence[Path]) -> None:
    for folder in reversed(created):
        with contextlib.suppress(OSError):
            os.rmdir(folder)  # only if empty: what was written stays


def _release(claim: _Claim) -> None:
    """Discard the claim's staging (if still pending), release its lock, remove its empty parents."""
    staged = _PENDING.pop(claim.path, None)
    if staged is not None:
        remove(staged)
        _STAGING.pop(staged, None)
    if _CLAIMS.get(claim.path) is claim:
        del _CLAIMS[claim.path]
    if claim.path in _COMMITTED:
        _COMMITTED.remove(claim.path)
    release_lock(claim.lock)
    _remove_created(claim.created)


@contextmanager
def claim_outputs(outputs: Sequence[Output], *, force: bool = False, inputs: Sequence[str | Path | None] = (),
                  command: str = "pincal", empty_ok: bool = False) -> Iterator[tuple[Path, ...]]:
    """Claim ``outputs`` for this process (module docstring); yields their absolute paths.

    While claimed, :func:`staged_directory` and :func:`atomic_file` on these paths stage their
    writing, and :func:`commit_outputs` moves it into place. On leaving, whatever was not
    committed is removed (a failure, an interruption), the locks are released, and parent
    folders made and left empty are removed.

    Args:
        outputs: What the command will write.
        force: Replace existing outputs (a folder only if it holds a pincal result alone).
        inputs: The files and folders the command reads (``None`` entries are skipped).
        command: What writes them, for the marker and the lock (``"pincal identify"``).
        empty_ok: An existing empty folder may be replaced without ``force``.

    Raises:
        OutputRefusedError: an output is an input or holds one, the current folder or a parent
            of it, the home folder, the root, a symbolic link, a file where a folder goes (or the
            reverse), a folder holding anything but a pincal result, or outputs overlap.
        OutputExistsError: an output exists and not ``force``.
        OutputBusyError: another live pincal run holds an output's lock.
    """
    paths = [_absolute(o.path) for o in outputs]
    check_apart(outputs, paths)
    claims: list[_Claim] = []
    try:
        for output, path in zip(outputs, paths):
            claims.append(_claim(output, path, force, empty_ok, inputs, command))
        yield tuple(paths)
    finally:
        for claim in reversed(claims):
            _release(claim)


def _with_path(exc: BaseException, path: Path) -> BaseException:
    """``exc``, or for an OSError that names no file (a failed ``write``), the same error naming ``path``."""
    if isinstance(exc, OSError) and exc.filename is None and exc.errno is not None:
        return OSError(exc.errno, exc.strerror or os.strerror(exc.errno), str(path))
    return exc


@contextmanager
def _staged(claim: _Claim) -> Iterator[Path]:
    """Yield ``claim``'s staging folder or file; complete (marker written), it waits for commit_outputs."""
    path = claim.path
    if claim.output.kind == FOLDER:
        tmp = sibling(path, "new")
        remove(tmp)
        os.mkdir(tmp)
        os.chmod(tmp, 0o777 & ~current_umask())
    else:
        tmp = sibling(path, "tmp")
        remove(tmp)
    _STAGING[tmp] = path
    _GIVEN[tmp] = Path(claim.output.path)
    try:
        yield tmp
        if claim.output.kind == FOLDER:
            write_marker(tmp, claim.command)
    except BaseException as exc:
        remove(tmp)
        _STAGING.pop(tmp, None)
        failure = _with_path(exc, path)
        if failure is exc:
            raise
        raise failure from exc
    _PENDING[path] = tmp


def _commit(claim: _Claim, staged: Path) -> None:
    path, output = claim.path, claim.output
    try:
        if os.path.lexists(path) and (claim.force or (claim.empty_ok and output.kind == FOLDER)):
            check_existing(output, path, claim.force, claim.empty_ok)  # as at the start: nothing added since
            if output.kind == FILE:
                os.replace(staged, path)
            else:
                swap(path, staged)
        else:
            rename_noreplace(staged, path)
    except FileExistsError:
        raise OutputExistsError(output.path, "was created while pincal ran; not replaced (nothing written)"
                                ) from None


def commit_outputs(paths: Sequence[str | Path] | None = None) -> list[Path]:
    """Move the complete staged outputs of this process's claims (or those of ``paths``) into
    place; returns their paths. A failing one is removed and raises; those before it stay."""
    wanted = None if paths is None else {_absolute(p) for p in paths}
    done = []
    for path in [p for p in _PENDING if wanted is None or p in wanted]:
        staged = _PENDING.pop(path)
        try:
            _commit(_CLAIMS[path], staged)
        except BaseException:
            remove(staged)
            raise
        finally:
            _STAGING.pop(staged, None)
        done.append(path)
        _COMMITTED.append(path)
    return done


def committed() -> tuple[Path, ...]:
    """The claimed outputs :func:`commit_outputs` has moved into place (while they stay claimed)."""
    return tuple(_COMMITTED)


def _in_staging(path: Path) -> bool:
    return any(s == path or s in path.parents for s in _STAGING)


@contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` that takes its place on success.

    ``path`` claimed (:func:`claim_outputs`): the file waits for :func:`commit_outputs`. Else it
    replaces ``path`` at once. On any exception the temporary file is removed and ``path`` is
    left as it was.
    """
    path = _absolute(path)
    claim = _CLAIMS.get(path)
    if claim is not None and claim.output.kind == FILE:
        with _staged(claim) as tmp:
            yield tmp
        return
    tmp = sibling(path, "tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        failure = _with_path(exc, path)
        if failure is exc:
            raise
        raise failure from exc


@contextmanager
def staged_directory(path: str | Path, force: bool = False, *, empty_ok: bool = False,
                     inputs: Sequence[str | Path | None] = (), command: str = "pincal (Python)") -> Iterator[Path]:
    """Yield a staging folder that becomes the folder ``path`` on success, with its marker.

    ``path`` inside a staging folder of this process (a writer filling it): written in place.
    ``path`` claimed: staged, waiting for :func:`commit_outputs`. Else claimed now (``force``,
    ``empty_ok``, ``inputs``, ``command`` as :func:`claim_outputs`) and moved into place on
    leaving. On any exception the staging folder is removed and ``path`` is left as it was. The
    folder's mode is ``0o777 & ~umask`` (0755 with the usual umask 022), as ``mkdir`` would
    make it; files written into it keep their own modes.
    """
    given, path = path, _absolute(path)
    if _in_staging(path):
        path.mkdir(parents=True, exist_ok=True)
        yield path
        return
    claim = _CLAIMS.get(path)
    if claim is not None and claim.output.kind == FOLDER:
        with _staged(claim) as tmp:
            yield tmp
        return
    with claim_outputs([Output(Path(given), FOLDER)], force=force, inputs=inputs, command=command, empty_ok=empty_ok):
        with _staged(_CLAIMS[path]) as tmp:
            yield tmp
        commit_outputs([path])
