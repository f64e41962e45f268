"""calibrate: find the camera's tilt and offsets (ox, oy, oz) from one percept.

  calibrate f f1               from percept f (the grid surface with a reference
                               2x2 brick centred on the origin) into f1's tilt,
                               ox, oy, oz (the push of thesis 4.1.2 included)
  calibrate f f1 --brick X,Z   the reference brick stands at d22(X,Z,0): its
                               lowest bin (default -1,-1: centred on the origin)
  calibrate f f1 --dry-run     only print what it found

Capture the percept first: fnect --capture f1 --into f.  Every field stays
adjustable by hand afterwards: fnect f1 --set tilt=21.8 oz=-640.
"""


from duplog.cli import ArgumentParser, add_register_option, print_outcome, run
from duplog.settings import check_name


def brick_arg(text):
    from duplog.errors import UsageError, ValidationError
    from duplog.vision.calibration import parse_brick
    try:
        return parse_brick(text)
    except ValidationError as exc:
        raise UsageError(f"--brick: {exc}") from None


def main(argv):
    p = ArgumentParser(prog="calibrate", description="Camera calibration from one percept.")
    p.add_argument("cloud", nargs="?", default="f", metavar="CLOUD", help="the percept (default f)")
    p.add_argument("capture", nargs="?", default="f1", metavar="CAPTURE",
                   help="the capture settings to set (default f1)")
    add_register_option(p)
    p.add_argument("--brick", default="-1,-1", metavar="X,Z", help="the reference brick's lowest bin (default -1,-1: centred on the origin)")
    p.add_argument("--dry-run", action="store_true", help="print, do not change the settings")
    a = p.parse_args(argv)
    check_name(a.cloud)
    check_name(a.capture)
    brick = brick_arg(a.brick)

    from duplog.register import Register
    from duplog.steps import calibrate_capture

    out = calibrate_capture(Register.attach(a.register), a.cloud, a.capture, brick, a.dry_run)
    print_outcome("calibrate", out)
    return 0


if __name__ == "__main__":
    run(main, prog="calibrate")
