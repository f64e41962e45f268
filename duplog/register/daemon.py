"""The register daemon: owns the names, types and lifetimes of a register's structures.

One daemon per register name and runtime directory.  It holds ``daemon.lock``
(flock) for its whole life, so "is a daemon alive?" is answered by the
kernel, not by a pid file that may lie; and it holds the flock of its
incarnation's marker in /dev/shm (shm.Incarnation), which says the same to
anyone looking at the segments, whatever runtime directory they resolve.
On start it sweeps what killed predecessors of this register left (the
segments of dead incarnations only, socket, lock files); on SIGTERM, SIGINT,
SIGHUP or a STOP request it unlinks every segment, the socket, the lock
files and the register directory itself.

It never touches the data of a structure after creating it (settings start
at their record defaults, which it writes once).  Clients map the segments
themselves; the daemon only answers the line protocol of protocol.py, one
short-lived thread per connection.

Run it with ``tools/datalab --start`` (daemonizes) or ``--foreground``.
"""

import fcntl
import os
import signal
import socket
import sys
import threading

from duplog.errors import (AlreadyRunningError, DuplogError, RegisterError, StructureExistsError,
                           UnknownStructureError, UsageError, ValidationError)
from duplog.files import write_atomic
from duplog.settings import SETTINGS_TYPES, check_name
from duplog.register import protocol
from duplog.register.paths import RegisterPaths
from duplog.register.shm import (TYPES, W_COUNT, W_VERSION, Incarnation, destroy_structure, init_structure,
                                 sweep_incarnations, unlink_segment)


def take_daemon_lock(paths):
    """flock daemon.lock exclusively; return its fd, or raise AlreadyRunningError."""
    while True:
        fd = os.open(paths.daemon_lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise AlreadyRunningError(f"register {paths.register!r} is already running") from None
        # A stopping daemon unlinks the file: make sure ours is still the one on disk.
        try:
            if os.stat(paths.daemon_lock).st_ino == os.fstat(fd).st_ino:
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)


def sweep(paths, keep=None, log=None):
    """Remove what dead daemons of this register left: their segments, socket, lock files.

    Segments go by incarnation (shm.sweep_incarnations: only those whose
    daemon is dead, never ``keep``, ours); the socket, pid file and lock files
    are this runtime directory's, whose daemon.lock the caller holds or found
    free.  Returns the number of segments removed.
    """
    swept = sweep_incarnations(paths, keep=keep, log=log)
    for p in (paths.socket, paths.pid_file):
        try:
            os.unlink(p)
        except FileNotFoundError:
            pass
    try:
        for f in os.listdir(paths.locks):
            os.unlink(os.path.join(paths.locks, f))
    except FileNotFoundError:
        pass
    return swept


def _log(line):
    print(f"datalab daemon: {line}", file=sys.stderr, flush=True)


class Daemon:
    def __init__(self, register=None):
        self.paths = RegisterPaths(register, create=True)
        self.paths.make_dirs()
        self.lock_fd = take_daemon_lock(self.paths)
        try:
            self.incarnation = Incarnation(self.paths)
        except BaseException:
            os.close(self.lock_fd)
            raise
        self.inc = self.incarnation.inc
        self.swept = sweep(self.paths, keep=self.inc, log=_log)
        self.structures = {}  # name -> (type, Header, sid)
        self.mutex = threading.Lock()
        self.stopping = threading.Event()
        os.umask(0o077)  # the daemon's files (socket, pid, log) are its user's only
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            self.sock.bind(self.paths.socket)
        except OSError as exc:
            self.incarnation.close()
            os.close(self.lock_fd)
            raise RegisterError(f"cannot make the control socket {self.paths.socket}: {exc.strerror}; "
                                f"set XDG_RUNTIME_DIR to a shorter directory") from None
        os.chmod(self.paths.socket, 0o600)
        self.sock.listen(64)
        self.sock.settimeout(0.1)
        write_atomic(self.paths.pid_file, f"{os.getpid()}\n")   # datalab --stop may need it whole

    # -- requests --------------------------------------------------------------
    def handle(self, verb, args):
        if verb == "PING":
            return ("duplog-register", protocol.PROTOCOL, os.getpid(), self.paths.register)
        if verb == "LIST":
            with self.mutex:
                return tuple(f"{n}:{t}:{h[W_COUNT]}:{h[W_VERSION]}"
                             for n, (t, h, _sid) in sorted(self.structures.items()))
        if verb == "INFO" and len(args) == 1:
            with self.mutex:
                entry = self.structures.get(args[0])
            if entry is None:
                raise UnknownStructureError(self._unknown(args[0]))
            return (entry[0], entry[2])
        if verb == "CREATE" and len(args) == 2:
            return self.create(*args)
        if verb == "REMOVE" and len(args) == 1:
            return self.remove(args[0])
        if verb == "STOP":
            self.stopping.set()
            return ()
        raise UsageError(f"unknown request {verb} with {len(args)} arguments")

    def _unknown(self, name):
        return (f"no structure {name!r} in register {self.paths.register!r}: see tools/datalab --list, "
                f"or create it with tools/datalab --add TYPE {name}")

    def create(self, name, type_):
        check_name(name)
        if type_ not in TYPES:
            raise ValidationError(f"unknown structure type {type_!r}: use one of {', '.join(TYPES)}")
        with self.mutex:
            if name in self.structures:
                raise StructureExistsError(
                    f"structure {name!r} exists already (a {self.structures[name][0]}): "
                    f"remove it first (tools/datalab --remove {name})")
            header, sid = init_structure(self.paths, self.inc, name, type_)
            try:
                if type_ in SETTINGS_TYPES:
                    from duplog.register.client import SettingsHandle
                    from duplog.register.shm import Structure
                    s = Structure(self.paths, self.inc, name, sid, type_)
                    try:
                        SettingsHandle(s).write(SETTINGS_TYPES[type_]())
                    finally:
                        s.close()
            except BaseException:
                destroy_structure(self.paths, self.inc, name, sid, header, timeout=0)  # nothing half-made stays
                header.close()
                raise
            self.structures[name] = (type_, header, sid)
        return ()

    def remove(self, name):
        check_name(name)
        with self.mutex:
            entry = self.structures.pop(name, None)
            if entry is None:
                raise UnknownStructureError(self._unknown(name))
            destroy_structure(self.paths, self.inc, name, entry[2], entry[1])
            try:
                entry[1].close()
            except BufferError:
                pass
        return ()

    def serve_connection(self, conn):
        try:
            conn.settimeout(5.0)
            f = conn.makefile("rb")
            while True:
                line = f.readline(protocol.MAX_LINE)
                if not line:
                    break
                try:
                    verb, args = protocol.decode_request(line)
                    answer = protocol.encode_ok(self.inc, *self.handle(verb, args))
                except DuplogError as exc:
                    answer = protocol.encode_error(exc)
                except Exception as exc:  # a bug of ours: answer, log, keep serving
                    print(f"datalab daemon: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
                    answer = protocol.encode_error(RegisterError(f"internal error: {exc}"))
                conn.sendall(answer)
        except OSError:
            pass
        finally:
            conn.close()

    # -- life --------------------------------------------------------------------
    def serve(self):
        for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
            signal.signal(sig, lambda *_: self.stopping.set())
        try:
            while not self.stopping.is_set():
                try:
                    conn, _ = self.sock.accept()
                except (socket.timeout, InterruptedError):
                    continue
                threading.Thread(target=self.serve_connection, args=(conn,), daemon=True).start()
        finally:
            self.cleanup()

    def cleanup(self):
        """Remove everything of this register: segments, socket, locks, directory."""
        with self.mutex:
            for name, (t, h, sid) in list(self.structures.items()):
                destroy_structure(self.paths, self.inc, name, sid, h, timeout=0.5)
            self.structures.clear()
        for seg in self.paths.segments(self.inc):
            if seg != self.paths.marker_segment(self.inc):
                unlink_segment(seg)
        for p in (self.paths.socket, self.paths.pid_file, self.paths.log_file, self.paths.daemon_lock):
            try:
                os.unlink(p)
            except FileNotFoundError:
                pass
        try:
            for f in os.listdir(self.paths.locks):
                os.unlink(os.path.join(self.paths.locks, f))
            os.rmdir(self.paths.locks)
            os.rmdir(self.paths.dir)
        except OSError:
            pass
        self.sock.close()
        self.incarnation.close()        # last: until now a sweeper sees us alive
        os.close(self.lock_fd)


def main(argv=None):
    """``python -m duplog.register.daemon [--register NAME]``: serve in the foreground."""
    argv = sys.argv[1:] if argv is None else argv
    register = None
    if argv[:1] == ["--register"] and len(argv) == 2:
        register = argv[1]
    elif argv:
        print("usage: python -m duplog.register.daemon [--register NAME]", file=sys.stderr)
        return 2
    try:
        d = Daemon(register)
    except DuplogError as exc:
        print(f"datalab daemon: error: {exc}", file=sys.stderr, flush=True)
        return 3 if isinstance(exc, AlreadyRunningError) else 2
    print(f"datalab daemon: register {d.paths.register!r} up (pid {os.getpid()}"
          + (f", swept {d.swept} stale segments" if d.swept else "") + ")", file=sys.stderr, flush=True)
    # Tell a parent waiting on our stdout that we are ready.
    if os.environ.get("DUPLOG_DAEMON_READY_FD"):
        try:
            fd = int(os.environ.pop("DUPLOG_DAEMON_READY_FD"))
            os.write(fd, b"ready\n")
            os.close(fd)
        except (ValueError, OSError):
            pass
    d.serve()
    return 0


if __name__ == "__main__":
    sys.exit(main())
