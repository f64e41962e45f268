"""Structures in POSIX shared memory: a root segment with a header, data generations.

Each structure is two kinds of segment (names in paths.py, all carrying
random tokens: the incarnation ``inc`` of the daemon that made it, the
structure's ``sid``, each data segment's ``did``):

- the **root**, 4096 bytes, never resized.  Its header is a row of aligned
  64-bit words (read and written as single machine words, no numpy needed):

  ====  ============  ====================================================
  word  field         meaning
  ====  ============  ====================================================
  0     magic         ``MAGIC``
  1     type          type code (TYPE_CODES)
  2     state         LIVE; REMOVED once the daemon removed the structure;
                      GONE once a sweep found its daemon dead
  3     version       seqlock counter: odd while a write is in progress
  4     gen           how many times the data grew (a counter)
  5     count         points (point cloud) or bytes of the main text
  6     count2        bytes of the annex (settings) or 0
  7     capacity      bytes of the current data segment
  8     writer        pid of the last writer
  9     layout        LAYOUT (format of this header)
  10    data          did of the current data segment
  11    incarnation   inc of the daemon that made the structure
  12    sid           the structure's token
  13    growing       did of a data segment being made (0: none)
  14    previous      did of the data segment it replaces (0: none)
  ====  ============  ====================================================

- the **data** segments.  A segment is never shrunk or resized while mapped
  (readers would die of SIGBUS); a write that needs more room records the
  new and the old did (growing, previous), creates the new segment, fills
  it, switches ``data`` in the header under the seqlock, unlinks the old one
  and clears the record.  A writer killed on the way leaves the record, and
  the next writer (under the lock) unlinks whichever of the two is not
  current, so no segment outlives its structure's use of it.  Readers notice
  the switch through the version and map the new segment.

Seqlock: a writer (holding the structure's flock exclusively, locks.py) makes
the version odd, writes, makes it even again.  A reader reads the version,
copies, and re-reads it; a changed or odd version means "copy again".  If the
version stays odd while the lock is free, the writer died mid-write: the data
are reported torn (TornWriteError) until the next complete write, which
starts from the odd version and leaves an even one greater than any before.
If it stays odd while the lock is held (the writer stopped: SIGSTOP, a
debugger), a reader gives up after locks.TIMEOUT (10 s) with a one-line
LockTimeoutError naming the writer's pid, as a writer waiting for the lock
does.  x86-64 keeps stores in order and loads in order, and every header
word is one aligned 8-byte access, which is all this needs from the hardware
(on a weakly ordered CPU such as ARM the seqlock would need memory barriers
that Python cannot issue; DupLog's machine, the Kinect's PC, is x86-64).

A write is short and is not interrupted by Ctrl-C, Ctrl-Z, SIGTERM, SIGHUP
or SIGQUIT (they are held back until it is whole, see Structure.write), so
only SIGKILL, SIGSTOP, a crash or power loss leaves a structure mid-write.

Incarnations: a client's handles belong to the daemon it attached to.  When
that daemon dies, the next sweep (a new start of the register, or
``datalab --sweep``) marks the dead incarnation's roots GONE before it
unlinks them, so that a client still holding them gets RegisterGoneError
("the register restarted: attach again") at its next read or write instead
of writing into memory nobody sees; the new daemon's structures have other
names (other tokens), which a client of the old one never learns.
"""

import fcntl
import mmap
import os
import signal
import stat
import time

import posix_ipc

from duplog.errors import (LockTimeoutError, RegisterError, RegisterGoneError, TornWriteError,
                           UnknownStructureError, WrongTypeError)
from duplog.register import locks
from duplog.register.locks import FileLock, lock_held
from duplog.register.paths import article, new_token, shm_path, token_int

MAGIC = int.from_bytes(b"DUPLOGR2", "little")
LAYOUT = 2
ROOT_SIZE = 4096
PAGE = mmap.PAGESIZE

LIVE, REMOVED, GONE = 1, 2, 3

TYPES = ("pointcloud", "capture", "octree", "visualization", "string")
TYPE_CODES = {t: i + 1 for i, t in enumerate(TYPES)}
CODE_TYPES = {i: t for t, i in TYPE_CODES.items()}

(W_MAGIC, W_TYPE, W_STATE, W_VERSION, W_GEN, W_COUNT, W_COUNT2, W_CAPACITY, W_WRITER, W_LAYOUT,
 W_DATA, W_INCARNATION, W_SID, W_GROWING, W_PREVIOUS) = range(15)

# Bytes per point in a point-cloud data segment: x, y, z float32 then r, g, b uint8.
POINT_BYTES = 15

# Signals held back during a write (see Structure.write).  SIGTSTP is Ctrl-Z:
# its default action stops the process, which would leave the write open.
_DEFERRED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGTSTP)

# A reader whose copies keep being overtaken by writes takes the shared lock
# after this many attempts, which guarantees progress.
_OPTIMISTIC_TRIES = 20
# A reader that finds a write in progress checks this often whether the
# writer is still alive (i.e. still holds the lock).
_ALIVE_CHECK = 0.001
# ... and calls its wait hook (see Structure.wait_hook) this often.
_HOOK_EVERY = 0.01
# Attempts at a fresh random name before a segment is given up on.
_NAME_TRIES = 8


def round_up(n):
    """Bytes rounded up to whole pages, at least one page."""
    return max(PAGE, -(-int(n) // PAGE) * PAGE)


def create_segment(name, size):
    """Create segment ``name`` (mode 0600) of ``size`` bytes; return its mmap.

    Raises posix_ipc.ExistentialError when the name is taken.
    """
    shm = posix_ipc.SharedMemory(name, posix_ipc.O_CREX, mode=0o600, size=size)
    try:
        os.fchmod(shm.fd, 0o600)  # whatever the umask
        try:
            # Reserve the pages now: a full /dev/shm then fails here, cleanly,
            # instead of killing a writer with SIGBUS later.
            os.posix_fallocate(shm.fd, 0, size)
        except OSError as exc:
            shm.close_fd()
            unlink_segment(name)
            raise RegisterError(
                f"cannot make a {size} byte shared-memory segment: {exc.strerror}; "
                f"free space in /dev/shm (df /dev/shm)") from None
        return mmap.mmap(shm.fd, size, mmap.MAP_SHARED, mmap.PROT_READ | mmap.PROT_WRITE)
    finally:
        shm.close_fd()


def create_fresh(make_name, size):
    """Create a segment under a fresh random token: ``make_name(token)`` -> name.

    Returns (token, mmap).  A name that exists (nobody can guess our tokens,
    but should one be taken) is passed over for another.
    """
    for _ in range(_NAME_TRIES):
        tok = new_token()
        try:
            return tok, create_segment(make_name(tok), size)
        except posix_ipc.ExistentialError:
            continue
    raise RegisterError(f"cannot make a shared-memory segment: {_NAME_TRIES} random names "
                        f"were taken in /dev/shm (ls -l /dev/shm shows by whom)")


def open_segment(name, populate=False):
    """Map an existing segment of ours (its size from fstat; never resizes it). None if absent."""
    try:
        shm = posix_ipc.SharedMemory(name)
    except posix_ipc.ExistentialError:
        return None
    try:
        st = os.fstat(shm.fd)
        if st.st_uid != os.getuid():
            raise RegisterError(f"{shm_path(name)} belongs to uid {st.st_uid}, not to you: "
                                f"it is not a segment of your register")
        if st.st_size == 0:
            return None
        flags = mmap.MAP_SHARED | (getattr(mmap, "MAP_POPULATE", 0) if populate else 0)
        return mmap.mmap(shm.fd, st.st_size, flags, mmap.PROT_READ | mmap.PROT_WRITE)
    finally:
        shm.close_fd()


def unlink_segment(name):
    """Unlink segment ``name``; quiet when it is already gone (or not ours to unlink)."""
    try:
        posix_ipc.unlink_shared_memory(name)
    except (posix_ipc.ExistentialError, posix_ipc.PermissionsError):
        pass


class Header:
    """The header words of a root segment (see the module docstring)."""

    def __init__(self, mm):
        self.mm = mm
        self.words = memoryview(mm).cast("Q")

    def __getitem__(self, i):
        return self.words[i]

    def __setitem__(self, i, v):
        self.words[i] = v

    def close(self):
        self.words.release()
        self.mm.close()


# --- incarnations (the daemon's side) ------------------------------------------

class Incarnation:
    """A daemon's marker segment ``/duplog.<uid>.<register>.<inc>``, flocked while it lives.

    The marker holds ``pid N`` for people; the flock is what counts (the
    kernel drops it when the daemon dies, however it dies).
    """

    def __init__(self, paths):
        self.paths = paths
        for _ in range(_NAME_TRIES):
            inc = new_token()
            path = shm_path(paths.marker_segment(inc))
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC | os.O_NOFOLLOW,
                             0o600)
            except FileExistsError:
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                # A sweeper may have taken it for a dead one's and unlinked it
                # before our flock: then ours is not the file on the name.
                if os.stat(path).st_ino != os.fstat(fd).st_ino:
                    raise FileNotFoundError
            except (BlockingIOError, FileNotFoundError):
                os.close(fd)
                continue
            os.fchmod(fd, 0o600)
            os.write(fd, f"pid {os.getpid()}\n".encode())
            self.inc, self.fd, self.path = inc, fd, path
            return
        raise RegisterError("cannot make the register's marker in /dev/shm: "
                            f"{_NAME_TRIES} random names were taken (ls -l /dev/shm)")

    def close(self):
        """Remove the marker (last of all: a sweeper then sees the incarnation dead)."""
        try:
            if os.stat(self.path).st_ino == os.fstat(self.fd).st_ino:
                os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)


def incarnation_alive(paths, inc):
    """True while the daemon of incarnation ``inc`` of ``paths.register`` lives (holds its marker)."""
    return lock_held(shm_path(paths.marker_segment(inc)))


def sweep_incarnations(paths, keep=None, log=None):
    """Remove the segments of this register's dead incarnations; returns how many.

    An incarnation is dead when nobody holds its marker's flock; the sweeper
    holds it while it works (a daemon being born under that token then picks
    another).  Roots are marked GONE before they are unlinked, so that a
    client of the dead daemon learns it (RegisterGoneError).  Entries of
    another user (who may plant files in /dev/shm under our prefix) are left
    alone and named in ``log`` (a callable taking a line), if given; those of
    a live incarnation (a same-named register of another runtime directory)
    are never touched.
    """
    from duplog.register.paths import parse_segment, shm_entries
    by_inc = {}
    uid = os.getuid()
    for e in shm_entries(paths.shm_prefix):
        seg = parse_segment(e)
        if seg is None or seg.register != paths.register or seg.inc == keep:
            continue
        try:
            st = os.lstat(shm_path(e))
        except FileNotFoundError:
            continue
        if st.st_uid != uid or not stat.S_ISREG(st.st_mode):
            if log is not None:
                log(f"left /dev/shm/{e} alone: it belongs to uid {st.st_uid}, not to us "
                    f"(it cannot block us: our names are random)")
            continue
        by_inc.setdefault(seg.inc, []).append(seg)
    swept = 0
    for inc, segs in sorted(by_inc.items()):
        marker = shm_path(paths.marker_segment(inc))
        fd = None
        try:
            fd = os.open(marker, os.O_RDONLY | os.O_CLOEXEC | os.O_NOFOLLOW)
        except OSError:
            pass
        if fd is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue            # alive
        try:
            for seg in sorted(segs, key=lambda g: g.kind != "root"):   # roots first: mark them GONE
                if seg.kind == "root":
                    mark_gone("/" + seg.entry)
                if seg.kind != "marker":
                    unlink_segment("/" + seg.entry)
                    swept += 1
            if fd is not None:
                try:
                    os.unlink(marker)
                    swept += 1
                except OSError:
                    pass
        finally:
            if fd is not None:
                os.close(fd)
    return swept


def mark_gone(name):
    """Set the state of root segment ``name`` GONE (its daemon is dead), waking its waiters."""
    try:
        mm = open_segment(name)
    except RegisterError:
        return
    if mm is None:
        return
    try:
        if len(mm) >= ROOT_SIZE:
            h = Header(mm)
            if h[W_MAGIC] == MAGIC and h[W_STATE] == LIVE:
                h[W_STATE] = GONE
            h.words.release()
    finally:
        mm.close()


def init_structure(paths, inc, name, type_, data_size=PAGE):
    """Create the segments and lock file of a new, empty structure (the daemon's job).

    Returns (root Header, sid): the daemon keeps the header mapped to list
    sizes and versions.  The header is written last, magic last of all, so
    nobody can take a half-made root for a structure.
    """
    size = round_up(data_size)
    for _ in range(_NAME_TRIES):
        sid = new_token()
        try:
            fd = os.open(paths.lock_file(name, sid),
                         os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC | os.O_NOFOLLOW, 0o600)
        except FileExistsError:
            continue
        os.close(fd)
        break
    else:
        raise RegisterError(f"cannot make the lock file of {name!r} in {paths.locks}")
    try:
        did, mm = create_fresh(lambda d: paths.data_segment(inc, name, sid, d), size)
        mm.close()
        try:
            root = create_segment(paths.root_segment(inc, name, sid), ROOT_SIZE)
        except posix_ipc.ExistentialError:      # nobody can guess sid; should it be taken
            raise RegisterError(f"the name {paths.root_segment(inc, name, sid)} is taken in "
                                f"/dev/shm (ls -l /dev/shm): try again") from None
    except BaseException:
        destroy_segments(paths, inc, name, sid)
        raise
    h = Header(root)
    h[W_TYPE] = TYPE_CODES[type_]
    h[W_STATE] = LIVE
    h[W_VERSION] = 0
    h[W_GEN] = 0
    h[W_COUNT] = 0
    h[W_COUNT2] = 0
    h[W_CAPACITY] = size
    h[W_WRITER] = 0
    h[W_DATA] = token_int(did)
    h[W_INCARNATION] = token_int(inc)
    h[W_SID] = token_int(sid)
    h[W_GROWING] = 0
    h[W_PREVIOUS] = 0
    h[W_LAYOUT] = LAYOUT
    h[W_MAGIC] = MAGIC
    return h, sid


def destroy_segments(paths, inc, name, sid):
    """Unlink every segment and the lock file of structure ``name`` (token ``sid``)."""
    for seg in paths.segments(inc, name, sid):
        unlink_segment(seg)
    try:
        os.unlink(paths.lock_file(name, sid))
    except FileNotFoundError:
        pass


def destroy_structure(paths, inc, name, sid, header=None, timeout=2.0):
    """Mark a structure removed (under its writer lock if it can be had) and unlink it all."""
    lock = FileLock(paths.lock_file(name, sid), f"structure {name!r}")
    got = False
    try:
        lock.acquire(True, timeout)
        got = True
    except (LockTimeoutError, UnknownStructureError):
        pass
    if header is not None:
        header[W_STATE] = REMOVED
        header[W_VERSION] = header[W_VERSION] + 2  # wake waiters; parity kept
    destroy_segments(paths, inc, name, sid)
    if got:
        lock.release()
    lock.close()


# --- a client's view -------------------------------------------------------------

class Structure:
    """A client's view of one structure: the mapped root, the current data, the lock.

    ``read(copy)`` and ``write(...)`` implement the seqlock; the typed handles
    in client.py decide what the bytes mean.  ``inc`` and ``sid`` are the
    tokens the daemon gave (Register.open); ``timeout`` bounds every wait
    for another writer (locks.TIMEOUT by default).  ``wait_hook``, if set,
    is called about every 10 ms while a read or write waits for another
    writer (a viewer checks there whether it was told to stop; it may raise).
    """

    def __init__(self, paths, inc, name, sid, type_=None, timeout=None):
        self.paths = paths
        self.inc = inc
        self.sid = sid
        self.name = name
        self.timeout = locks.TIMEOUT if timeout is None else timeout
        self.wait_hook = None
        self.root_name = paths.root_segment(inc, name, sid)
        mm = open_segment(self.root_name)
        if mm is None:
            raise UnknownStructureError(self._unknown())
        self.header = Header(mm)
        h = self.header
        if h[W_MAGIC] != MAGIC or h[W_LAYOUT] != LAYOUT:
            self.header.close()
            raise RegisterError(
                f"structure {name!r} has a header this DupLog does not know: restart the register "
                f"(tools/datalab --stop; tools/datalab --start)")
        if h[W_INCARNATION] != token_int(inc) or h[W_SID] != token_int(sid):
            self.header.close()
            raise RegisterError(f"structure {name!r}: its segment {self.root_name} is not the one "
                                f"the register made: restart the register")
        self.type = CODE_TYPES.get(h[W_TYPE], "?")
        if type_ is not None and type_ != self.type:
            self.header.close()
            raise WrongTypeError(
                f"structure {name!r} is {article(self.type)}, not {article(type_)}: pick {article(type_)} "
                f"(tools/datalab --list)")
        try:
            self.lock = FileLock(paths.lock_file(name, sid), f"structure {name!r}", eager=True)
        except UnknownStructureError:
            self.header.close()
            raise
        self._data = None
        self._data_id = None

    def _unknown(self):
        return (f"no structure {self.name!r} in register {self.paths.register!r}: "
                f"see tools/datalab --list, or create it with tools/datalab --add TYPE {self.name}")

    def data_name(self, did):
        return self.paths.data_segment(self.inc, self.name, self.sid, did)

    # -- header ----------------------------------------------------------------
    @property
    def version(self):
        return self.header[W_VERSION]

    def _check_live(self):
        state = self.header[W_STATE]
        if state == LIVE:
            return
        if state == GONE:
            raise RegisterGoneError(
                f"register {self.paths.register!r} restarted (its daemon died) since this tool "
                f"attached: attach again (run the tool again)")
        raise UnknownStructureError(
            f"structure {self.name!r} was removed from register {self.paths.register!r}: "
            f"see tools/datalab --list")

    def _busy(self, waited):
        pid = self.header[W_WRITER]
        return LockTimeoutError(
            f"structure {self.name!r} has been in the middle of a write for {waited:g} s: its writer "
            f"(pid {pid}) is stopped or stuck; resume it (kill -CONT {pid}) or end it (kill {pid}), "
            f"then try again")

    def wait(self, version, timeout=None):
        """Block until the version differs from ``version``; return the new one.

        Polls the header word with sleeps growing from 0.1 to 1 ms, and to
        2 ms after a second without change (a change is seen within one or
        two milliseconds; an idle waiter costs about 1 % of a core).  A write in progress is waited
        out, so the version returned is that of a complete write (or the odd
        version of a torn one, which read() then reports); a write that stays
        in progress longer than the structure's timeout (its writer stopped)
        raises LockTimeoutError, unless ``timeout`` (s) runs out first: then
        the unchanged version is returned.  A structure removed, or of a
        register that died, returns at once (read() then says which).
        """
        words = self.header.words
        started = time.monotonic()
        deadline = None if timeout is None else started + timeout
        pause = 0.0001
        while True:
            v = words[W_VERSION]
            if v != version or words[W_STATE] != LIVE:
                if v & 1 and words[W_STATE] == LIVE:
                    busy = time.monotonic() + self.timeout
                    try:
                        w = self._wait_even(v, busy if deadline is None else min(deadline, busy))
                    except TornWriteError:
                        return words[W_VERSION]
                    if w is None:
                        if words[W_STATE] != LIVE:
                            return words[W_VERSION]
                        if deadline is not None and time.monotonic() >= deadline:
                            return version      # the caller's timeout ran out first
                        raise self._busy(self.timeout)
                    return w
                return v
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                return v
            time.sleep(pause)
            # After a second of quiet, 2 ms (an idle viewer costs about 1 % of a core).
            pause = min(pause * 1.5, 0.001 if now - started < 1.0 else 0.002)

    # -- data --------------------------------------------------------------------
    def _map(self, did):
        """The data mmap of segment ``did`` (None if it is already gone)."""
        if self._data_id == did:
            return self._data
        mm = open_segment(self.data_name(did), populate=True)
        if mm is None:
            return None
        self._drop_data()
        self._data, self._data_id = mm, did
        return mm

    def _drop_data(self):
        if self._data is not None:
            try:
                self._data.close()
            except BufferError:
                pass  # a caller still holds a view; the mapping goes with it
        self._data, self._data_id = None, None

    def _torn(self):
        return TornWriteError(
            f"structure {self.name!r} is torn: its writer (pid {self.header[W_WRITER]}) died "
            f"mid-write; write it again")

    def read(self, copy):
        """Run ``copy(data_mmap, count, count2, capacity)`` on a consistent state.

        ``copy`` must copy out what it needs (it may be run several times).
        Raises TornWriteError when the last writer died mid-write, and
        LockTimeoutError when a write stays in progress longer than the
        structure's timeout (its writer stopped).
        """
        words = self.header.words
        if self.lock.held == "ex":
            # We are the writer (read-modify-write): nothing can change under us.
            # (Never go through _wait_even here: a shared flock on our own
            # descriptor would convert, then drop, our exclusive one.)
            self._check_live()
            if words[W_VERSION] & 1:
                raise self._torn()
            return self._copy_current(copy)
        deadline = time.monotonic() + self.timeout
        for attempt in range(_OPTIMISTIC_TRIES):
            v1 = words[W_VERSION]
            if v1 & 1:
                v1 = self._wait_even(v1, deadline)
                if v1 is None:
                    self._check_live()
                    raise self._busy(self.timeout)
            self._check_live()
            did, count, count2, cap = words[W_DATA], words[W_COUNT], words[W_COUNT2], words[W_CAPACITY]
            if words[W_VERSION] != v1:
                continue
            mm = self._map(did)
            if mm is None or len(mm) < cap:
                continue
            out = copy(mm, count, count2, cap)
            if words[W_VERSION] == v1:
                return out
        # Overtaken by writes again and again: read under the shared lock.
        self.lock.acquire(False, max(0.0, deadline - time.monotonic()),
                          holder=lambda: words[W_WRITER], hook=self.wait_hook)
        try:
            self._check_live()
            if words[W_VERSION] & 1:
                raise self._torn()
            return self._copy_current(copy)
        finally:
            self.lock.release()

    def _copy_current(self, copy):
        """Copy with writers excluded (we hold the lock, shared or exclusive)."""
        words = self.header.words
        mm = self._map(words[W_DATA])
        if mm is None or len(mm) < words[W_CAPACITY]:
            raise RegisterError(
                f"structure {self.name!r} lost its data segment: remove and re-create it "
                f"(tools/datalab --remove {self.name}; tools/datalab --add {self.type} {self.name})")
        return copy(mm, words[W_COUNT], words[W_COUNT2], words[W_CAPACITY])

    def _wait_even(self, v, deadline=None):
        """A write is in progress (version ``v`` odd): wait for it, or report it torn.

        Returns the even version, or None when ``deadline`` (monotonic) passes
        first or the structure is no longer LIVE (the caller tells which).
        """
        words = self.header.words
        if self.lock.held == "ex":  # we hold the writer lock: nobody else is writing
            raise self._torn()
        last_check = time.monotonic()
        next_hook = last_check + _HOOK_EVERY
        pause = 0.00005
        while True:
            time.sleep(pause)
            pause = min(pause * 2, 0.0005)
            v = words[W_VERSION]
            if not v & 1:
                return v
            if words[W_STATE] != LIVE:
                return None
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                return None
            if self.wait_hook is not None and now >= next_hook:
                next_hook = now + _HOOK_EVERY
                self.wait_hook()
            if now - last_check >= _ALIVE_CHECK:
                last_check = now
                if self.lock.try_acquire(False):
                    try:
                        v = words[W_VERSION]
                        if v & 1:  # nobody writes, yet the version is odd
                            raise self._torn()
                        return v
                    finally:
                        self.lock.release()

    def is_torn(self):
        """True when the last writer died mid-write (checked under the shared lock)."""
        if not self.header[W_VERSION] & 1:
            return False
        if not self.lock.try_acquire(False):
            return False  # a live writer is at work
        try:
            return bool(self.header[W_VERSION] & 1)
        finally:
            self.lock.release()

    def locked(self, timeout=None):
        """Context manager: hold the writer lock (for read-modify-write)."""
        return _Locked(self, self.timeout if timeout is None else timeout)

    def write(self, nbytes, fill, count, count2=0, keep=None):
        """Write under the seqlock; the caller holds the writer lock (see locked()).

        Ctrl-C, Ctrl-Z, SIGTERM, SIGHUP and SIGQUIT are held back for the few
        milliseconds of the write and delivered right after it, so that a
        tool stopped by them never leaves a structure mid-write (SIGKILL
        does; that is what the torn state is for).

        ``nbytes``: bytes the data need; ``fill(data_mmap, capacity)`` writes
        them; ``count``/``count2`` go to the header.  When the data do not
        fit, a new data segment of at least twice the old capacity is made.
        ``keep(old_mm, new_mm)``, if given, is called on growth before
        ``fill`` (for appends, which keep what was there).
        """
        # Only the main thread may set handlers (elsewhere signal.signal raises
        # ValueError and nothing is held back).  Not a signal mask: numpy's threads would take a process signal the
        # main thread blocks, and its default action would kill us mid-write.
        pending = []
        saved = {}
        for sig in _DEFERRED:
            try:
                saved[sig] = signal.signal(sig, lambda signum, frame: pending.append(signum))
            except (ValueError, OSError):
                pass
        try:
            self._write(nbytes, fill, count, count2, keep)
        finally:
            # SIGINT (first in _DEFERRED) back last: a Ctrl-C from here on raises
            # KeyboardInterrupt only once every other handler is back.
            for sig, handler in reversed(list(saved.items())):
                signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
            for sig in pending:
                signal.raise_signal(sig)

    def _mend(self):
        """Unlink what a writer killed while growing the data left (we hold the lock)."""
        words = self.header.words
        growing, previous = words[W_GROWING], words[W_PREVIOUS]
        if not (growing or previous):
            return
        current = words[W_DATA]
        for did in (growing, previous):
            if did and did != current:
                unlink_segment(self.data_name(did))
        words[W_GROWING] = 0
        words[W_PREVIOUS] = 0

    def _write(self, nbytes, fill, count, count2, keep):
        words = self.header.words
        self._check_live()
        self._mend()
        v = words[W_VERSION]
        start = v + 1 if not v & 1 else v + 2  # odd; a torn (odd) version is passed over
        cap = words[W_CAPACITY]
        did = words[W_DATA]
        old = None
        if nbytes > cap:
            new_cap = round_up(max(nbytes, 2 * cap))
            words[W_PREVIOUS] = did

            def name(tok):
                words[W_GROWING] = token_int(tok)   # recorded before the segment exists
                return self.data_name(tok)
            new, mm = create_fresh(name, new_cap)
            new_did = token_int(new)
            words[W_WRITER] = os.getpid()
            words[W_VERSION] = start
            if keep is not None:
                keep(self._map(did), mm)
            fill(mm, new_cap)
            self._drop_data()
            self._data, self._data_id = mm, new_did
            words[W_DATA] = new_did
            words[W_GEN] = words[W_GEN] + 1
            words[W_CAPACITY] = new_cap
            old = did
        else:
            mm = self._map(did)
            if mm is None:
                raise RegisterError(
                    f"structure {self.name!r} lost its data segment: remove and re-create it "
                    f"(tools/datalab --remove {self.name}; tools/datalab --add {self.type} {self.name})")
            words[W_WRITER] = os.getpid()
            words[W_VERSION] = start
            fill(mm, cap)
        words[W_COUNT] = count
        words[W_COUNT2] = count2
        words[W_VERSION] = start + 1
        if old is not None:
            unlink_segment(self.data_name(old))
            words[W_GROWING] = 0
            words[W_PREVIOUS] = 0

    def touch(self):
        """Bump the version without changing the data."""
        with self.locked():
            self._check_live()
            v = self.header[W_VERSION]
            if v & 1:
                raise self._torn()
            self.header[W_VERSION] = v + 2

    def close(self):
        self._drop_data()
        self.lock.close()
        try:
            self.header.close()
        except BufferError:
            pass


class _Locked:
    def __init__(self, s, timeout):
        self.s, self.timeout = s, timeout

    def __enter__(self):
        s = self.s
        s.lock.acquire(True, self.timeout, holder=lambda: s.header[W_WRITER], hook=s.wait_hook)
        try:
            s._check_live()     # a structure removed, or a register that died, while we waited
        except BaseException:
            s.lock.release()
            raise
        return s

    def __exit__(self, *exc):
        self.s.lock.release()
