"""Files DupLog writes and reads: one atomic writer, capped reads of regular files.

Writing.  Every file a tool writes (point clouds, settings, screenshots,
LDraw and JSON: bytes made in memory) goes through :func:`write_atomic`,
and a recording through :func:`atomic_directory`: the data go to a temporary name in
the target's own directory, are flushed to the disk (fsync), and are renamed
onto the target only when whole, so that a reader sees the old file or the
new one, never half of one.  On failure (a full disk, a write error) the
temporary file is removed and the error is one line (FileFormatError).  The
temporary name says who made it, ``NAME.duplog-tmp-<pid>-<8 hex>[.ext]``: one
left by a writer that was killed (SIGKILL, SIGTERM) is removed by the next
write of the same target once that pid is dead.

Reading.  :func:`read_capped` reads a regular file only (a FIFO would block,
/dev/zero never ends: both are refused before a byte is read) and at most a
given number of bytes; :func:`check_nesting` caps the nesting of JSON or
TOML text before a recursive parser sees it.

Kept free of numpy: light tools import this.
"""

import contextlib
import errno
import os
import re
import stat

from duplog.errors import FileFormatError
from duplog.procs import pid_alive

_TMP_TAG = ".duplog-tmp-"
_swept = set()          # directories and targets swept by this process already


def temp_name(path, suffix=None):
    """A fresh temporary path beside ``path``: ``NAME.duplog-tmp-<pid>-<8 hex>`` + ``suffix``.

    ``suffix`` defaults to the target's extension, for writers that pick the
    format by the name.
    """
    d, base = os.path.split(os.path.abspath(path))
    if suffix is None:
        suffix = os.path.splitext(base)[1]
    return os.path.join(d, f"{base}{_TMP_TAG}{os.getpid()}-{os.urandom(4).hex()}{suffix}")


def sweep_stale(path):
    """Remove the temporaries of ``path`` that killed writers left (their pid is dead).

    Runs once per target and process; returns the names removed.
    """
    d, base = os.path.split(os.path.abspath(path))
    if (d, base) in _swept:
        return []
    _swept.add((d, base))
    return _sweep(d, re.compile(re.escape(base + _TMP_TAG) + r"(\d+)-[0-9a-f]{8}(\.[^/]*)?$"))


def sweep_stale_dirs(folder, prefix):
    """Remove the directories ``<prefix><pid>-*`` in ``folder`` whose process ``pid`` is dead.

    For scratch directories a process makes and removes itself (the replay
    stages of kinect.freenect): one whose maker was killed is removed by the
    next maker.  Returns the names removed.
    """
    return _sweep(folder, re.compile(re.escape(prefix) + r"(\d+)-"), dirs_only=True)


def _sweep(folder, pattern, dirs_only=False):
    """Remove the entries of ``folder`` matching ``pattern`` (group 1: a pid) whose pid is dead."""
    import shutil
    removed = []
    try:
        entries = os.listdir(folder)
    except OSError:
        return removed
    for e in entries:
        m = pattern.match(e)
        if not m or int(m.group(1)) == os.getpid() or pid_alive(int(m.group(1))):
            continue
        full = os.path.join(folder, e)
        is_dir = os.path.isdir(full) and not os.path.islink(full)
        if dirs_only and not is_dir:
            continue
        try:
            shutil.rmtree(full) if is_dir else os.unlink(full)
            removed.append(e)
        except OSError:
            pass
    return removed


def write_error(path, exc):
    """A FileFormatError for OSError ``exc`` while writing ``path`` (one line, with the way out)."""
    why = exc.strerror or str(exc)
    if getattr(exc, "errno", None) in (errno.ENOSPC, errno.EDQUOT):
        folder = os.path.dirname(os.path.abspath(path))
        return FileFormatError(f"cannot write {path}: {why}: free some space (df {folder}) "
                               f"or write elsewhere")
    return FileFormatError(f"cannot write {path}: {why}")


def _fsync_dir(d):
    try:
        fd = os.open(d, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _fsync_file(path):
    fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _commit(tmp, path):
    """fsync ``tmp``, rename it onto ``path``, fsync the directory."""
    _fsync_file(tmp)
    os.replace(tmp, path)
    _fsync_dir(os.path.dirname(os.path.abspath(path)))


def _check_target(path):
    d = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(d):
        raise FileFormatError(f"cannot write {path}: no directory {d}")
    if os.path.isdir(path):
        raise FileFormatError(f"cannot write {path}: it is a directory")


def write_atomic(path, data):
    """Write ``data`` (bytes or str, UTF-8) to ``path`` atomically (see the module docstring).

    On any exception the temporary is removed and ``path`` is left as it
    was; an OSError (a full disk) is a one-line FileFormatError.
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    _check_target(path)
    sweep_stale(path)
    tmp = temp_name(path)
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
        finally:
            os.close(fd)
        _commit(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise write_error(path, exc) from None
    except BaseException:
        _remove(tmp)
        raise


@contextlib.contextmanager
def atomic_directory(path):
    """``with atomic_directory(path) as tmp:`` fill the new directory ``tmp``; it becomes ``path``.

    ``path`` must not exist, or be an empty directory.  Every file is
    fsynced before the rename; on any exception the temporary directory is
    removed with all it holds.
    """
    import shutil
    path = os.path.abspath(path)
    parent = os.path.dirname(path)
    if not os.path.isdir(parent):
        raise FileFormatError(f"cannot write {path}: no directory {parent}")
    if os.path.lexists(path) and (not os.path.isdir(path) or os.listdir(path)):
        raise FileFormatError(f"cannot write {path}: it exists and is not an empty directory: "
                              f"choose a new one")
    sweep_stale(path)
    tmp = temp_name(path, "")
    try:
        os.mkdir(tmp, 0o777)
        yield tmp
        for e in os.listdir(tmp):
            _fsync_file(os.path.join(tmp, e))
        _fsync_dir(tmp)
        os.replace(tmp, path)           # onto an empty directory, or a new name
        _fsync_dir(parent)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise write_error(path, exc) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _remove(p):
    try:
        os.unlink(p)
    except OSError:
        pass


_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


# --- per-user caches (the logic store, kept simulator frames) --------------------

CACHE_ENV = "DUPLOG_CACHE"


def cache_directory():
    """The per-user cache directory (not created), or None when ``$DUPLOG_CACHE`` is ``off``.

    ``$DUPLOG_CACHE`` if set, else ``$XDG_CACHE_HOME/duplog``, else ``~/.cache/duplog``.
    """
    env = os.environ.get(CACHE_ENV)
    if env:
        return None if env.strip().lower() == "off" else os.path.abspath(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "duplog")


def private_directory(path):
    """Create ``path`` (mode 0700) if missing; True if it is a directory only this user can use."""
    try:
        os.makedirs(path, mode=0o700, exist_ok=True)
        st = os.lstat(path)
    except OSError:
        return False
    return (stat.S_ISDIR(st.st_mode) and st.st_uid == os.geteuid()
            and stat.S_IMODE(st.st_mode) & 0o077 == 0)


def private_file(st):
    """Whether an ``os.fstat`` result is a regular file of this user that no one else may use."""
    return (stat.S_ISREG(st.st_mode) and st.st_uid == os.geteuid()
            and stat.S_IMODE(st.st_mode) & 0o077 == 0)


def kept_directory(name):
    """``name``/ in the per-user cache directory (created 0700), or None where none is private."""
    base = cache_directory()
    if base is None or not private_directory(base):
        return None
    d = os.path.join(base, name)
    return d if private_directory(d) else None


def read_kept(directory, name, limit):
    """The bytes of kept file ``name``, or None: missing, longer than ``limit``, or not
    this user's regular file without group or other permissions (a symlink, a FIFO, mode
    0644, another owner)."""
    try:
        fd = os.open(os.path.join(directory, name), os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if not private_file(st) or st.st_size > limit:
            return None
        chunks, got = [], 0
        while got < st.st_size:
            chunk = os.read(fd, st.st_size - got)
            if not chunk:
                break
            chunks.append(chunk)
            got += len(chunk)
        return b"".join(chunks)
    except OSError:
        return None
    finally:
        os.close(fd)


def write_kept(directory, name, parts, keep):
    """Keep ``parts`` (bytes) as file ``name``: a 0600 temporary renamed onto it; then at most
    ``keep`` files stay in ``directory`` (the oldest go).  A failure (a full disk) costs
    only the keeping."""
    path = os.path.join(directory, name)
    tmp = temp_name(path, "")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
        try:
            for part in parts:
                view = memoryview(part)
                while view:
                    view = view[os.write(fd, view):]
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError:
        _remove(tmp)
        return
    try:
        stamped = []
        for n in os.listdir(directory):
            try:
                stamped.append((os.lstat(os.path.join(directory, n)).st_mtime_ns, n))
            except OSError:
                continue
        for _, n in sorted(stamped, reverse=True)[keep:]:
            os.unlink(os.path.join(directory, n))
    except OSError:
        pass


def digest_files(paths, *extra):
    """A hex digest of files' names and contents (a missing file counts as such) and ``extra`` texts."""
    import hashlib
    h = hashlib.sha256()
    for path in paths:
        h.update(os.path.basename(path).encode() + b"\0")
        try:
            with open(path, "rb") as f:
                h.update(f.read())
        except OSError:
            h.update(b"?")
        h.update(b"\0")
    for e in extra:
        h.update(str(e).encode() + b"\0")
    return h.hexdigest()


def file_kind(mode):
    """'a FIFO', 'a directory', ... for a stat mode that is not a regular file's."""
    for test, word in _KINDS:
        if test(mode):
            return word
    return "not a regular file"


def open_regular(path, what, error=FileFormatError):
    """Open ``path`` for reading, refusing anything but a regular file; returns (fd, size).

    Opened without blocking (a FIFO with no writer would hang ``open``), so a
    FIFO, a device or a directory is refused before a byte is read.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise error(f"cannot read {path}: {exc.strerror}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{path} is {file_kind(st.st_mode)}, not a file: {what} must be a regular file")
    except BaseException:
        os.close(fd)
        raise
    return fd, st.st_size


def read_capped(path, limit, what, error=FileFormatError):
    """The bytes of regular file ``path``, at most ``limit`` of them (else ``error``)."""
    fd, size = open_regular(path, what, error)
    try:
        if size > limit:
            raise error(f"{path} has {size} bytes: too big for {what} (at most {limit})")
        chunks, got = [], 0
        while got <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - got))
            if not chunk:
                break
            chunks.append(chunk)
            got += len(chunk)
    except OSError as exc:
        raise error(f"cannot read {path}: {exc.strerror}") from None
    finally:
        os.close(fd)
    if got > limit:
        raise error(f"{path} has more than {limit} bytes: too big for {what}")
    return b"".join(chunks)


_NESTING = re.compile(r'"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|[\[\]{}]')


def parse_problem(exc):
    """What a JSON or TOML parser's exception says, in DupLog's terms (for one-line errors)."""
    if isinstance(exc, RecursionError):
        return "nested too deeply"
    if isinstance(exc, ValueError) and "int_max_str_digits" in str(exc):
        return "it holds an integer of more than 4300 digits"  # Python's limit on int(str)
    return str(exc)


def check_nesting(text, limit, what, error=FileFormatError):
    """Refuse JSON or TOML ``text`` nested deeper than ``limit`` (brackets in strings do not count)."""
    depth = 0
    for m in _NESTING.finditer(text):
        c = m.group()
        if c in "[{":
            depth += 1
            if depth > limit:
                line = text.count("\n", 0, m.start()) + 1
                raise error(f"{what} is nested more than {limit} deep (line {line}): "
                            f"it is not what DupLog writes")
        elif c in "]}":
            depth -= 1
