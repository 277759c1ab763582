"""worlds: the world zoo's command line (DESIGN §5).

  worlds draw --count N --seed S --out DIR [--small]
writes DIR/world_000.yaml ... world_<N-1>.yaml, drawn deterministically from S over the whole
space of DESIGN §10 (satloc.worlds.draw). --small draws the same worlds with a 12-18 s drive (150-300 m)
and a camera of about 320 px wide (the make test regression).
"""
import argparse
import sys


def parse_args(argv):
    p = argparse.ArgumentParser(prog='worlds', description=__doc__.split('\n\n')[0])
    sub = p.add_subparsers(dest='command', metavar='draw')
    d = sub.add_parser('draw', prog='worlds draw', help='write N drawn world YAMLs')
    d.add_argument('--count', type=int, required=True, help='how many worlds (>= 1)')
    d.add_argument('--seed', type=int, required=True, help='the draw\'s seed (the same seed, the same files)')
    d.add_argument('--out', required=True, help='folder to write world_000.yaml ... into')
    d.add_argument('--small', action='store_true', help="a 12-18 s drive (150-300 m) and a camera about 320 px wide")
    args = p.parse_args(argv)
    if args.command is None:
        p.error('a command is required: draw')
    if args.count < 1:
        d.error('--count must be at least 1, not %d' % args.count)
    return args


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from satloc.worlds.draw import DrawError, draw_worlds
    try:
        paths = draw_worlds(args.count, args.seed, args.out, small=args.small)
    except DrawError as e:
        print('worlds: error: %s' % e, file=sys.stderr)
        return 2
    except OSError as e:
        print('worlds: error: --out %s: %s' % (getattr(e, 'filename', None) or args.out, e.strerror or e),
              file=sys.stderr)
        return 2
    print('worlds: %d worlds (seed %d%s) in %s' % (len(paths), args.seed, ', small' if args.small else '', args.out))
    return 0
