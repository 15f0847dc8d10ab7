"""The C toolchain of fldisc: the compiler, and the private, bounded cache of built libraries.

:func:`build` is the one place where generated C is compiled and loaded. A library is built once
per source text and build environment: it is cached on disk under ``$FLDISC_CACHE`` (default
``~/.cache/fldisc``), named by the SHA-256 of its source, the compiler's command and version,
the flags, the architecture, the Python ABI and the fldisc version (:func:`build_key`), so a
notebook that is run again or a test process that builds the same scheme loads it without
compiling. The cache folder is private (created with mode 0700; a folder owned by another user
or writable by others is refused, and a private folder under the temporary directory is used
instead) and bounded (the least recently used libraries beyond ``CACHE_MAX_FILES`` files or
``CACHE_MAX_BYTES`` bytes are removed).

Every failure here (no compiler, a failing or hanging compiler, no usable cache folder, a
library that does not load) raises :class:`~fldisc.errors.CompilationError` with the reason;
callers then use their pure-Python paths.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shlex
import shutil
import signal
import stat
import subprocess
import sys
import sysconfig
import tempfile
import warnings
from collections.abc import Sequence
from functools import lru_cache
from importlib import metadata
from pathlib import Path

from ..errors import CompilationError, CompilationWarning

#: Flags of every build: optimized, position independent, IEEE semantics kept (no fast-math, so
#: that NaN and infinity checks work and results match the numpy paths to rounding).
CFLAGS = ("-O3", "-fno-math-errno", "-shared", "-fPIC", "-std=c99")

#: Seconds a compiler run may take before it is stopped (``$FLDISC_COMPILE_TIMEOUT`` overrides).
COMPILE_TIMEOUT = 120.0

#: Bounds of the cache folder: beyond them the least recently used libraries are removed.
CACHE_MAX_FILES = 500
CACHE_MAX_BYTES = 200 * 2**20


class CompilerUnavailable(CompilationError):
    """No C compiler: the generated-C paths are not available on this machine.

    Raised by :func:`build`; the simulation loops then use their pure-Python paths.

    Examples
    --------
    >>> from fldisc.errors import CompilationError
    >>> from fldisc.numeric import toolchain
    >>> issubclass(toolchain.CompilerUnavailable, CompilationError)
    True
    """


def compiler() -> tuple[str, ...] | None:
    """The command that runs the C compiler, or None when there is none.

    ``$CC`` when it is set, split like a shell would (``CC="gcc -m64"`` gives the compiler
    and its flag), with its program resolved on the PATH; else the first of ``cc``, ``gcc``,
    ``clang`` found. A ``$CC`` whose program is not found gives None: it is honoured, never
    replaced by another compiler.

    Returns
    -------
    tuple of str or None
        The program's full path, then the flags given in ``$CC``.

    Examples
    --------
    >>> from fldisc.numeric import toolchain
    >>> cc = toolchain.compiler()
    >>> cc is None or cc[0].startswith("/")
    True
    """
    return _compiler(os.environ.get("CC"))


@lru_cache(maxsize=8)
def _compiler(cc: str | None) -> tuple[str, ...] | None:
    if cc is not None and cc.strip():
        try:
            words = shlex.split(cc)
        except ValueError:
            return None
        path = shutil.which(words[0])
        return None if path is None else (path, *words[1:])
    for cand in ("cc", "gcc", "clang"):
        if shutil.which(cand):
            return (shutil.which(cand),)
    return None


def compiler_problem() -> str:
    """Why there is no compiler (for warnings): an unusable ``$CC``, or none found.

    Returns
    -------
    str

    Examples
    --------
    >>> from fldisc.numeric import toolchain
    >>> isinstance(toolchain.compiler_problem(), str)
    True
    """
    cc = os.environ.get("CC")
    if cc is not None and cc.strip():
        return f"the compiler CC={cc!r} is not found on the PATH"
    return "no C compiler found (set CC, or install gcc)"


@lru_cache(maxsize=8)
def compiler_version(cc: tuple[str, ...]) -> str:
    """The first line the compiler prints for ``--version`` (part of the cache key).

    Parameters
    ----------
    cc : tuple of str
        The command of :func:`compiler`.

    Returns
    -------
    str
        Its version line, or ``"unknown (…)"`` when it prints none.

    Examples
    --------
    >>> from fldisc.numeric import toolchain
    >>> cc = toolchain.compiler()
    >>> cc is None or len(toolchain.compiler_version(cc)) > 0
    True
    """
    try:
        status, out, err = run_bounded([*cc, "--version"], min(10.0, _timeout()))
    except OSError as exc:  # TimeoutError included
        return f"unknown ({type(exc).__name__})"
    lines = (out or err).strip().splitlines()
    return lines[0] if lines else f"unknown (exit status {status})"


def run_bounded(argv: Sequence[str], timeout: float) -> tuple[int, str, str]:
    """Run ``argv`` with no input and at most ``timeout`` seconds; on timeout its whole process
    group (the program and whatever it started) is killed.

    Parameters
    ----------
    argv : sequence of str
    timeout : float
        Seconds.

    Returns
    -------
    (int, str, str)
        The exit status, standard output and standard error.

    Raises
    ------
    OSError
        When the program cannot be started.
    TimeoutError
        When it runs longer than ``timeout`` (after its process group is killed).

    Examples
    --------
    >>> from fldisc.numeric import toolchain
    >>> toolchain.run_bounded(["/bin/sh", "-c", "echo hi"], 10)
    (0, 'hi\\n', '')
    """
    proc = subprocess.Popen(list(argv), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the program and the processes it started
        proc.communicate()
        raise TimeoutError(f"{argv[0]} ran longer than {timeout:g} s") from None
    return proc.returncode, out, err


def build_key(cc: Sequence[str], source: str) -> str:
    """The hash that names a library: its source and everything its binary depends on.

    Parameters
    ----------
    cc : sequence of str
        The compiler's command (see :func:`compiler`).
    source : str
        The C source.

    Returns
    -------
    str
        24 hexadecimal digits of the SHA-256 of the compiler's command and version, the
        flags, the machine's architecture, the Python ABI, the fldisc version and the source.

    Examples
    --------
    >>> from fldisc.numeric import toolchain
    >>> len(toolchain.build_key(("/bin/true",), "int x;"))
    24
    >>> toolchain.build_key(("/bin/true",), "int x;") == toolchain.build_key(("/bin/true", "-m64"), "int x;")
    False
    """
    parts = [*cc, compiler_version(tuple(cc)), *CFLAGS, platform.machine(),
             sysconfig.get_config_var("SOABI") or sys.implementation.cache_tag or "", _version(),
             source]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:24]


@lru_cache(maxsize=1)
def _version() -> str:
    try:
        return metadata.version("fldisc")
    except metadata.PackageNotFoundError:  # pragma: no cover - fldisc runs installed
        return "unknown"


def cache_dir() -> Path:
    """Where built libraries are kept: a private folder, created on first use.

    ``$FLDISC_CACHE``, default ``~/.cache/fldisc``, created with mode 0700. When that folder
    cannot be created, or is owned by another user or writable by others, a private folder
    ``fldisc-<uid>`` under the temporary directory is used instead, with a
    :class:`~fldisc.errors.CompilationWarning` saying why.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    CompilationError
        When neither folder is usable.

    Examples
    --------
    >>> from fldisc.numeric import toolchain
    >>> folder = toolchain.cache_dir()
    >>> folder.is_dir(), oct(folder.stat().st_mode & 0o022)
    (True, '0o0')
    """
    default = os.environ.get("FLDISC_CACHE") or str(Path(os.path.expanduser("~")) / ".cache" / "fldisc")
    try:
        return private_dir(Path(default))
    except OSError as exc:
        first = exc
    fallback = Path(tempfile.gettempdir()) / f"fldisc-{os.getuid()}"
    try:
        folder = private_dir(fallback)
    except OSError as exc:
        raise CompilationError(f"no usable cache folder for generated C: {first}; and {exc}") from None
    warnings.warn(f"fldisc: the cache of generated C is in {folder}: {first}", CompilationWarning,
                  stacklevel=2)
    return folder


def private_dir(folder: Path) -> Path:
    """``folder``, created with mode 0700 if missing, after checking that it is a directory
    owned by this user and not writable by group or others.

    Parameters
    ----------
    folder : pathlib.Path

    Returns
    -------
    pathlib.Path
        The folder.

    Raises
    ------
    OSError
        When it cannot be created, is not a directory, is owned by another user, or is
        writable by group or others (the message says which).

    Examples
    --------
    >>> import os, tempfile
    >>> from pathlib import Path
    >>> from fldisc.numeric import toolchain
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     shared = Path(tmp) / "shared"
    ...     _ = shared.mkdir(), os.chmod(shared, 0o777)
    ...     toolchain.private_dir(shared)
    Traceback (most recent call last):
    ...
    PermissionError: the cache folder ... is writable by group or others (mode 0o777); refusing to load libraries from it
    """
    folder = Path(folder)
    try:
        folder.mkdir(mode=0o700, parents=True)
    except FileExistsError:
        pass
    info = folder.lstat()
    if not stat.S_ISDIR(info.st_mode):
        raise NotADirectoryError(f"the cache folder {folder} is not a directory")
    if info.st_uid != os.getuid():
        raise PermissionError(f"the cache folder {folder} is owned by another user (uid {info.st_uid}); "
                              f"refusing to load libraries from it")
    if info.st_mode & 0o022:
        raise PermissionError(f"the cache folder {folder} is writable by group or others "
                              f"(mode {oct(info.st_mode & 0o777)}); refusing to load libraries from it")
    return folder


def build(source: str, tag: str = "fldisc") -> ctypes.CDLL:
    """Compile ``source`` into a shared library (or load the cached one) and return it.

    The one place where generated C is compiled and loaded. A cached library that does not
    load (truncated, or removed by another process meanwhile) is rebuilt. After a build, the
    least recently used libraries beyond the cache's bounds are removed.

    Parameters
    ----------
    source : str
        C source.
    tag : str, optional
        The prefix of the library's file name (default ``"fldisc"``).

    Returns
    -------
    ctypes.CDLL
        The library ``<cache_dir>/<tag>_<build_key>.so``.

    Raises
    ------
    CompilerUnavailable
        When no C compiler is found.
    CompilationError
        When the compiler fails (the message ends with its stderr, or gives its exit status),
        runs longer than ``COMPILE_TIMEOUT`` seconds, no cache folder is usable, or the built
        library does not load.

    Examples
    --------
    >>> import ctypes, sympy as sp
    >>> from fldisc.numeric import ccode, toolchain
    >>> a = sp.Symbol("a")
    >>> twice = ccode.c_function("twice", [("x", [a])], [2 * a])
    >>> call = "void call(const double *x, double *o) { twice(x, o); }"
    >>> lib = toolchain.build(twice + chr(10) + call, "doctest")
    >>> lib.call.restype = None
    >>> out = (ctypes.c_double * 1)()
    >>> lib.call((ctypes.c_double * 1)(1.5), out)
    >>> out[0]
    3.0
    """
    cc = compiler()
    if cc is None:
        raise CompilerUnavailable(compiler_problem())
    folder = cache_dir()
    target = folder / f"{tag}_{build_key(cc, source)}.so"
    if target.exists():
        try:
            return _load(target)
        except OSError as exc:
            warnings.warn(f"fldisc: the cached library {target.name} does not load ({exc}); rebuilding it",
                          CompilationWarning, stacklevel=2)
            target.unlink(missing_ok=True)
    _compile(cc, source, target)
    try:
        lib = _load(target)
    except OSError as exc:
        raise CompilationError(f"the library built by {shlex.join(cc)} does not load: {exc}") from None
    evict(folder)
    return lib


def _load(target: Path) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(target))
    os.utime(target)  # its time of last use, for the eviction of the least recently used
    return lib


def _timeout() -> float:
    try:
        value = float(os.environ.get("FLDISC_COMPILE_TIMEOUT", COMPILE_TIMEOUT))
    except ValueError:
        return COMPILE_TIMEOUT
    return value if value > 0 else COMPILE_TIMEOUT


def _compile(cc: tuple[str, ...], source: str, target: Path) -> None:
    """Run the compiler on ``source`` into ``target`` (atomically), within the time limit."""
    limit = _timeout()
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        c_file, out = Path(tmp) / "kernel.c", Path(tmp) / "kernel.so"
        c_file.write_text(source)
        try:
            status, _, err = run_bounded([*cc, *CFLAGS, "-o", str(out), str(c_file), "-lm"], limit)
        except TimeoutError:
            raise CompilationError(f"the compiler {shlex.join(cc)} did not finish in {limit:g} s "
                                   f"(FLDISC_COMPILE_TIMEOUT); stopped it") from None
        except OSError as exc:
            raise CompilationError(f"the compiler {shlex.join(cc)} does not run: {exc}") from None
        if status != 0 or not out.is_file():
            why = err.strip()[-2000:] or f"no message, exit status {status}"
            raise CompilationError(f"building generated C failed ({shlex.join(cc)}): {why}")
        os.replace(out, target)  # atomic: a concurrent build of the same source is harmless


def evict(folder: Path, max_files: int | None = None, max_bytes: int | None = None,
          pattern: str = "*.so") -> list[Path]:
    """Remove the least recently used libraries of ``folder`` beyond the bounds.

    Parameters
    ----------
    folder : pathlib.Path
        A cache folder.
    max_files, max_bytes : int, optional
        The bounds (default ``CACHE_MAX_FILES`` and ``CACHE_MAX_BYTES``).
    pattern : str, optional
        The files counted and removed (default ``"*.so"``, the libraries; ``"*.c"`` for the
        cached generated sources).

    Returns
    -------
    list of pathlib.Path
        The libraries removed, oldest first.

    Examples
    --------
    >>> import os, tempfile
    >>> from pathlib import Path
    >>> from fldisc.numeric import toolchain
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     for i in range(3):
    ...         _ = (Path(tmp) / f"loop_{i}.so").write_bytes(b"x" * 10)
    ...         os.utime(Path(tmp) / f"loop_{i}.so", (i, i))
    ...     [p.name for p in toolchain.evict(Path(tmp), max_files=2)]
    ['loop_0.so']
    """
    max_files = CACHE_MAX_FILES if max_files is None else max_files
    max_bytes = CACHE_MAX_BYTES if max_bytes is None else max_bytes
    libs = []
    for path in folder.glob(pattern):
        try:
            info = path.stat()
        except OSError:
            continue
        libs.append((info.st_mtime, info.st_size, path))
    libs.sort()
    total, removed = sum(size for _, size, _ in libs), []
    for _, size, path in libs:
        if len(libs) - len(removed) <= max_files and total <= max_bytes:
            break
        path.unlink(missing_ok=True)
        total -= size
        removed.append(path)
    return removed
