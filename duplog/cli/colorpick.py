"""colorpick: learn the colour of the blocks in view as a qualitative colour of o1.

  colorpick f o1 r             blocks of one colour (here red) on the grid surface,
                               captured into f: their colour and hue spread become
                               o1's red and red's spread
  colorpick f o1 r --dry-run   only print it
  colorpick f o1 r --force     take it even where it would be refused
  --capture f1                 the capture settings that align the percept (default f1)

A pick is refused (one line, exit 2, o1 unchanged) when nothing of that
colour is in view (or only the grid and the table), when blocks of several
colours are in view, when the colour in view is not of the colour asked
for, or when its hues spread wider than the vision.colorpick MAX_SPREAD
degrees (mixed colours or light).  Repeat for each colour (r, g, b, y); with o1's chroma rule a pick holds
under other light too.  Calibrate the camera first (calibrate): only the
points inside grid G and above the grid surface count.
"""


from duplog.cli import ArgumentParser, add_register_option, print_outcome, run
from duplog.settings import check_name


def main(argv):
    p = ArgumentParser(prog="colorpick", description="Colour calibration from the blocks in view.")
    p.add_argument("cloud", metavar="CLOUD", help="the percept with blocks of one colour (e.g. f)")
    p.add_argument("octree", metavar="OCTREE", help="the octree settings to set (o1)")
    p.add_argument("colour", metavar="COLOUR", help="the qualitative colour: r, g, b or y")
    p.add_argument("--capture", default="f1", metavar="NAME", help="capture settings (default f1)")
    add_register_option(p)
    p.add_argument("--dry-run", action="store_true", help="print, do not change the settings")
    p.add_argument("--force", action="store_true", help="pick even what would be refused")
    a = p.parse_args(argv)
    for n in (a.cloud, a.octree, a.capture):
        check_name(n)
    from duplog.vision.colorpick import check_code
    check_code(a.colour)

    from duplog.register import Register
    from duplog.steps import pick_colour_into

    out = pick_colour_into(Register.attach(a.register), a.cloud, a.octree, a.colour, a.capture,
                           a.dry_run, a.force)
    print_outcome("colorpick", out)
    return 0


if __name__ == "__main__":
    run(main, prog="colorpick")
