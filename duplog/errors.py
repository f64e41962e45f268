"""The project's own exception types.

Every error a user can cause is a :class:`DuplogError`.  The console tools turn
one into a single line on standard error and exit with :attr:`exit_code`
(2 for bad usage or bad input), never a traceback.  Messages name the problem
and, where there is one, the way out: :func:`advice` adds the way out to an
error from below, :func:`about` the option it is about.
"""

import contextlib


class DuplogError(Exception):
    """Base of every DupLog error; ``exit_code`` is the tool's exit status."""

    exit_code = 2


class UsageError(DuplogError):
    """The command line does not make sense."""


class ValidationError(DuplogError, ValueError):
    """A value (a settings field, a name, an array shape) is out of range."""


class ReplaySourceError(UsageError):
    """A scan was asked of a capture source that replays one recording (it needs four views)."""


# --- the register -----------------------------------------------------------

class RegisterError(DuplogError):
    """Something about the register or one of its structures."""


class NoRegisterError(RegisterError):
    """No register daemon is running under that name."""


class RegisterGoneError(RegisterError):
    """The register this tool attached to died or was restarted: its structures are not the live ones."""


class UnknownStructureError(RegisterError):
    """The register holds no structure of that name."""


class WrongTypeError(RegisterError):
    """The structure exists but is of another type than the tool needs."""


class StructureExistsError(RegisterError):
    """A structure of that name exists already."""


class TornWriteError(RegisterError):
    """The structure's last writer died in the middle of a write."""


class LockTimeoutError(RegisterError):
    """A lock could not be had in time."""


class AlreadyRunningError(RegisterError):
    """A daemon already serves this register (datalab --start exits 3 for it)."""


class StopTimeoutError(DuplogError):
    """A process told to stop (a viewer, a capture loop) did not stop in time."""


# --- files and devices ------------------------------------------------------

class FileFormatError(DuplogError):
    """A file (point cloud, settings, recording) is not what it claims to be."""


class RecordingError(FileFormatError):
    """A fakenect recording is missing, incomplete or corrupt."""


class EndOfRecordingError(RecordingError):
    """A recording has no more frames to give."""


class DeviceError(DuplogError):
    """The Kinect (or its library) cannot be used."""


class NoKinectError(DeviceError):
    """No Kinect v1 is connected."""


class DevicePermissionError(DeviceError):
    """A Kinect is connected, but this user may not open it."""


# --- vision -----------------------------------------------------------------

class VisionError(DuplogError):
    """Steps I and II cannot go on with this data."""


class CalibrationError(VisionError):
    """Calibration found no table plane or no reference brick."""


class EmptyCloudError(VisionError):
    """A point cloud holds no (finite) points."""


class NotInGridError(VisionError):
    """No point falls inside grid G: the camera is not calibrated."""


class ColourPickError(VisionError):
    """A colour pick refused: nothing of the colour in view, several colours, or the wrong colour."""


class MissingViewError(VisionError):
    """A view that integration needs is empty or absent."""


# --- logic ------------------------------------------------------------------

class RepresentationError(DuplogError):
    """A bin, block or assembly representation is malformed."""


class AssemblyError(RepresentationError):
    """An assembly breaks the set or construction restrictions (SR1-SR4, CR1-CR9)."""


class KnowledgeBaseError(DuplogError):
    """A knowledge base cannot be loaded or answered."""


# --- viewer -----------------------------------------------------------------

class ViewerError(DuplogError):
    """A viewer cannot show what it was asked to show."""


# --- adding to a message -----------------------------------------------------

@contextlib.contextmanager
def advice(text, *types):
    """Within: a DuplogError (of ``types``, default any) gets ``text`` added to its message.

    The library's messages name the problem in library terms; the tool adds
    the flag that fixes it (``advice("vis v1 --set structure=p1")``).  A
    message that ends in ``:`` takes ``text`` as its tail; others get it in
    parentheses; no ``text`` adds nothing.  The exception keeps its type.
    """
    try:
        yield
    except (types or DuplogError) as exc:
        if not text:
            raise
        msg = str(exc)
        raise type(exc)(f"{msg} {text}" if msg.endswith(":") else f"{msg} ({text})") from None


@contextlib.contextmanager
def about(flag, *types):
    """Within: a DuplogError (of ``types``, default any) is said to be about ``flag``.

    ``with about(f"--replay {path}"): ...`` turns "no such directory ..." into
    "--replay DIR: no such directory ...", same type.
    """
    try:
        yield
    except (types or DuplogError) as exc:
        raise type(exc)(f"{flag}: {exc}") from None
