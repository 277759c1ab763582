"""simulate: synthetic stereo drives with ground truth, satellite and road maps (DESIGN §5)."""
import argparse
import json
import sys

from satloc.sim.config import PRESETS, WorldError, load_world


def parse_args(argv):
    p = argparse.ArgumentParser(prog='simulate', description=__doc__)
    src = p.add_mutually_exclusive_group()
    src.add_argument('--preset', choices=PRESETS, help='a built-in world')
    src.add_argument('--world', help='a world YAML (DESIGN §10)')
    p.add_argument('--out', help='dataset folder to write (with --bench: the sim.json to write)')
    p.add_argument('--bench', action='store_true', help='measure the speed (pairs/s at 1024x768 and the '
                   'paper_2km generation time) and write the JSON to --out')
    p.add_argument('--bench-quick', action='store_true', help='with --bench: skip the paper_2km generation')
    p.add_argument('--bench-runs', type=int, default=3, help='with --bench: runs of the rendering rate (median)')
    p.add_argument('--bench-generate-runs', type=int, default=1,
                   help='with --bench: paper_2km generations (median; about 5 min each)')
    p.add_argument('--bench-keep', help='with --bench: leave the paper_2km dataset in this folder')
    p.add_argument('--seed', type=int, help='overrides the world seed')
    p.add_argument('--raw', action='store_true', help='write stereo/*/image_raw with radial-tangential '
                   'distortion (sensor.raw_distortion) and the matching calibration, instead of image_rect')
    p.add_argument('--bag-compression', choices=('none', 'lz4', 'bz2'), default='none',
                   help='chunk compression of drive.bag (default none: rendered images barely compress, '
                   'and decompressing them costs every reader of the bag CPU at each frame)')
    p.add_argument('--max-frames', type=int, help='stop after this many frames (quick looks)')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.add_argument('--json', action='store_true', help='print the summary as JSON')
    args = p.parse_args(argv)
    if args.out is None:
        p.error('--out is required')
    if not args.bench and not (args.preset or args.world):
        p.error('one of --preset or --world is required')
    return args


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.bench:
        from satloc.sim.bench import run_bench
        try:
            result = run_bench(args.out, quick=args.bench_quick, runs=args.bench_runs,
                               generate_runs=args.bench_generate_runs, keep=args.bench_keep)
        except (WorldError, ImportError, OSError) as e:
            print('simulate: error: %s' % e, file=sys.stderr)
            return 2
        print('simulate bench: %s' % json.dumps(result))
        return 0
    try:
        world = load_world(path=args.world, preset=args.preset, seed=args.seed)
        from satloc.sim.simulate import simulate
        summary = simulate(world, args.out, progress=not args.quiet, max_frames=args.max_frames, raw=args.raw,
                           bag_compression=args.bag_compression)
    except WorldError as e:
        print('simulate: error: %s' % e, file=sys.stderr)
        return 2
    except ImportError as e:
        print('simulate: error: %s' % e, file=sys.stderr)
        return 2
    except OSError as e:
        print('simulate: error: %s: %s' % (getattr(e, 'filename', None) or args.out, e.strerror or e),
              file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(summary))
    else:
        print('simulate: %s -> %s' % (args.preset or args.world, args.out))
        print('  %d frames, %.0f m in %.1f s of drive; %d roads, %d scenery solids, %d moving cars'
              % (summary['frames'], summary['distance_m'], summary['duration_s'], summary['roads'],
                 summary['statics'], summary['moving_cars']))
        print('  satellite %dx%d px (misregistered by %.2f m); rendering %.1f pairs/s; total %.1f s'
              % (tuple(summary['satellite_px']) + (summary['misregistration_m'], summary['pairs_per_s'],
                                                   summary['total_s'])))
    return 0
