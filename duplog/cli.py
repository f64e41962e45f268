"""What every console tool shares: error reporting and exit codes.

Kept free of heavy imports: a tool that only touches strings starts in tens of
milliseconds.
"""

import os
import sys

from .errors import DuplogError


def run(main, argv=None, prog=None):
    """Run ``main(argv)`` as a tool: DuplogError -> one line on stderr, exit 2.

    ``main`` returns an exit status (None meaning 0).  Ctrl-C exits 130 and a
    closed downstream pipe exits quietly, as console programs should.
    """
    prog = prog or os.path.basename(sys.argv[0])
    if argv is None:
        argv = sys.argv[1:]
    try:
        status = main(argv)
    except DuplogError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        sys.exit(130)
    except BrokenPipeError as exc:
        if not _stdout_closed():
            print(f"{prog}: error: a pipe closed: {exc.strerror}", file=sys.stderr)
            sys.exit(1)
        # Downstream closed our standard output (``| head``): not an error of ours.
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        sys.exit(0)
    sys.exit(status or 0)


def _stdout_closed():
    """True when standard output is a pipe whose reader has gone."""
    import select
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLERR)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (OSError, ValueError, AttributeError):
        return False



class ArgumentParser:
    """argparse's parser, but a usage error is one line and exit 2.

    Built lazily so that importing this module costs nothing.
    """

    def __new__(cls, *args, **kwargs):
        import argparse

        from .errors import UsageError

        class _Parser(argparse.ArgumentParser):
            def error(self, message):
                raise UsageError(f"{message} (see {self.prog} --help)")

        return _Parser(*args, **kwargs)


def read_text_arg(value):
    """An argument that may be ``-`` for standard input."""
    if value == "-":
        return sys.stdin.read()
    return value
