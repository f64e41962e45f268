"""Child processes: a worker or a console tool with its output in a log file; its last words;
stopping it.

The libfreenect worker (duplog.kinect.freenect), the simulator worker
(duplog.capture.sources) and the live scan's grouping worker (duplog.live)
are started with :func:`start` (``python -c CODE``), the tools that run
beside a window or a shell (the studio's camera and live scan, vis -r's
viewer) with :func:`tool` (``python -m duplog TOOL``); both are reported
(:func:`last_line`, :func:`last_words`) and stopped (:func:`stop`) alike.
Kept free of numpy.
"""

import subprocess
import sys
import tempfile


def spawn(argv, stdout=None, **popen):
    """Run ``argv``: (Popen, log file).

    Its standard error goes to the log (a temporary file), and so does its
    standard output unless ``stdout`` says otherwise; ``popen``: more
    subprocess.Popen arguments (stdin, pass_fds, start_new_session, env, ...).
    """
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen(list(argv), stdout=log if stdout is None else stdout, stderr=log,
                            close_fds=True, **popen)
    return proc, log


def start(code, args=(), stdout=None, **popen):
    """A worker: ``python -c CODE ARGS...`` (see :func:`spawn`)."""
    return spawn([sys.executable, "-c", code, *map(str, args)], stdout, **popen)


def tool(name, *args, **popen):
    """A console tool: ``python -m duplog NAME ARGS...``, standard input and output closed
    (see :func:`spawn`; its one-line error is :func:`last_line` of the log)."""
    popen.setdefault("stdin", subprocess.DEVNULL)
    return spawn([sys.executable, "-m", "duplog", name, *map(str, args)], subprocess.DEVNULL, **popen)


def last_line(log):
    """The last line of a log that is not blank, or ""."""
    log.seek(0)
    lines = [x for x in log.read().decode(errors="replace").splitlines() if x.strip()]
    return lines[-1].strip() if lines else ""


def last_words(proc, log):
    """Once the worker ended: its log's last line and how it ended, as one line of text."""
    import signal
    proc.wait()
    rc = proc.returncode
    if rc < 0:
        try:
            how = f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            how = f"killed by signal {-rc}"
    else:
        how = f"exit status {rc}"
    return f"{last_line(log)} ({how})".strip()


def read_into(pipe, buf):
    """Fill ``buf`` (anything with the buffer protocol) from a binary pipe; False at its end."""
    view = memoryview(buf).cast("B")
    got = 0
    while got < len(view):
        n = pipe.readinto(view[got:])
        if not n:
            return False
        got += n
    return True


def stop(proc, log, pipes=(), timeout=2.0):
    """Close our ends of its ``pipes`` (a worker ends when its input closes), wait, else kill."""
    for p in pipes:
        try:
            p.close()
        except OSError:
            pass
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    log.close()
