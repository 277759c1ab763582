"""The ``maps fetch`` sub-command: arguments, the key, the progress bar and the bundle."""
import datetime
import os
import sys

import yaml
from tqdm import tqdm

from satloc.fetch import google, mercator, xyz
from satloc.fetch.area import area_from_bbox, area_from_centre
from satloc.fetch.client import FetchError, ImageClient, default_cache_dir, scrub
from satloc.mapbundle import BundleError, write_bundle

KEY_ENV = "SATLOC_MAPS_KEY"


def read_key(key_file):
    """The API key from --key-file, else $SATLOC_MAPS_KEY, else None. Never printed."""
    if key_file:
        try:
            with open(key_file, encoding="utf-8") as f:
                key = f.read().strip()
        except (OSError, UnicodeDecodeError) as e:
            raise FetchError("--key-file %s: cannot read it (%s)" % (key_file,
                                                                   e.__class__.__name__))
        if not key:
            raise FetchError("--key-file %s: the file is empty" % key_file)
        return key
    return os.environ.get(KEY_ENV) or None


def add_arguments(p):
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--bbox", nargs=4, type=float, metavar=("LAT0", "LON0", "LAT1", "LON1"),
                       help="south-west and north-east corners, WGS84 degrees")
    where.add_argument("--centre", nargs=2, type=float, metavar=("LAT", "LON"),
                       help="centre of the area (with --size-m)")
    p.add_argument("--size-m", nargs=2, type=float, metavar=("W", "H"),
                   help="width (east) and height (north) of the area around --centre, metres")
    scale = p.add_mutually_exclusive_group(required=True)
    scale.add_argument("--zoom", type=int, metavar="Z", help="Web Mercator zoom level")
    scale.add_argument("--resolution", type=float, metavar="R",
                       help="bundle metres per pixel (picks the smallest zoom at least as fine)")
    p.add_argument("--source", required=True, choices=("xyz", "google"))
    p.add_argument("--url", metavar="TEMPLATE", help="xyz: tile URL template with {z} {x} {y} "
                   "(required); google: endpoint (default: the public Static Maps API)")
    p.add_argument("--road-url", metavar="TEMPLATE", help="xyz: template of a road-map tile "
                   "server (roads dark on light) for road.png")
    p.add_argument("--out", required=True, metavar="BUNDLE", help="bundle folder to write")
    p.add_argument("--key-file", metavar="FILE", help="file holding the API key "
                   "(default: $%s)" % KEY_ENV)
    p.add_argument("--cache", metavar="DIR", help="tile cache (default: $SATLOC_CACHE or "
                   "~/.cache/satloc/tiles)")
    p.add_argument("--rate", type=float, default=4.0, metavar="REQ_PER_S",
                   help="at most this many requests per second (default %(default)s)")
    p.add_argument("--retries", type=int, default=4, help="retries of a transient failure "
                   "(default %(default)s)")
    p.add_argument("--backoff", type=float, default=0.5, metavar="S", help="first retry delay; "
                   "doubles each time (default %(default)s s)")
    p.add_argument("--timeout", type=float, default=20.0, metavar="S",
                   help="per-request time-out (default %(default)s s)")
    p.add_argument("--missing", choices=("fail", "unknown"), default="fail",
                   help="on a 404 tile: stop, or leave its pixels unknown (default %(default)s)")
    p.add_argument("--max-tiles", type=int, default=10000, metavar="N",
                   help="refuse boxes needing more requests (default %(default)s)")
    p.add_argument("--tile-size", type=int, default=256, help="xyz tile side in px "
                   "(default %(default)s)")
    p.add_argument("--subdomains", default="abc", help="xyz: values of {s} (default abc)")
    p.add_argument("--scale", type=int, choices=(1, 2), default=1,
                   help="google: image scale (2 = twice the pixels per patch)")
    p.add_argument("--overlap", type=float, default=0.25, help="google: patch overlap as a "
                   "fraction of a side (default %(default)s)")
    p.add_argument("--crop", type=int, default=24, metavar="PX", help="google: logo rows cut "
                   "from the bottom of each patch, logical px (default %(default)s)")
    p.add_argument("--no-road", action="store_true", help="google: skip the road-map patches")
    p.add_argument("--insecure-http", action="store_true",
                   help="allow plain http to remote hosts (a warning is printed)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _area(args):
    if args.centre is not None:
        if args.size_m is None:
            raise FetchError("--centre needs --size-m W H")
        return area_from_centre(args.centre[0], args.centre[1], *args.size_m)
    if args.size_m is not None:
        raise FetchError("--size-m goes with --centre, not --bbox")
    return area_from_bbox(*args.bbox)


def _zoom(args, area, tile, scale):
    if args.zoom is not None:
        if not 0 <= args.zoom <= 23:
            raise FetchError("--zoom must be within 0..23, got %d" % args.zoom)
        return args.zoom
    if not args.resolution > 0:
        raise FetchError("--resolution must be > 0 m/px, got %g" % args.resolution)
    try:
        return mercator.zoom_for_resolution(args.resolution * scale, [area.lat0, area.lat1],
                                            tile)
    except ValueError as e:
        raise FetchError("--resolution: %s" % e)


def _fetch(args, area, key, client, bar):
    if args.source == "xyz":
        if not args.url:
            raise FetchError("--source xyz needs --url TEMPLATE with {z}, {x} and {y}")
        zoom = _zoom(args, area, args.tile_size, 1)
        return xyz.fetch_xyz(area, zoom, args.resolution, args.url, client, bar,
                             road_template=args.road_url, key=key, missing=args.missing,
                             max_tiles=args.max_tiles, tile=args.tile_size,
                             subdomains=args.subdomains or "abc")
    zoom = _zoom(args, area, 256, args.scale)
    return google.fetch_google(area, zoom, args.scale, key, client, bar,
                               resolution=args.resolution, base=args.url or google.DEFAULT_URL,
                               overlap=args.overlap, crop=args.crop, with_road=not args.no_road,
                               max_tiles=args.max_tiles)


def run(args):
    key = read_key(args.key_file)
    try:
        area = _area(args)
        if args.rate <= 0 or args.retries < 0 or args.timeout <= 0 or args.backoff < 0:
            raise FetchError("--rate and --timeout must be > 0, --retries and --backoff >= 0")
        client = ImageClient(args.cache or default_cache_dir(), rate=args.rate,
                             retries=args.retries, backoff_s=args.backoff,
                             timeout_s=args.timeout, insecure_http=args.insecure_http,
                             secrets=(key,))
        with tqdm(total=0, unit="img", file=sys.stderr, disable=args.quiet,
                  desc="maps fetch") as bar:
            result = _fetch(args, area, key, client, bar)
        road = result.road
        write_bundle(args.out, result.rgb, result.resolution, result.origin, result.geo_origin,
                     road=road, satellite_valid=result.valid)
        info = dict(result.info, bbox=[area.lat0, area.lon0, area.lat1, area.lon1],
                    fetched_utc=datetime.datetime.now(datetime.timezone.utc).isoformat(),
                    requests=client.stats["requests"], cached=client.stats["cached"],
                    retries=client.stats["retries"])
        with open(os.path.join(args.out, "fetch.yaml"), "w", encoding="utf-8") as f:
            f.write("# provenance of this bundle (maps fetch); no key is stored\n")
            f.write(scrub(yaml.safe_dump(info, sort_keys=True), (key,)))
    except (FetchError, BundleError) as e:
        raise type(e)(scrub(str(e), (key,))) from None
    h, w = result.valid.shape
    print("maps: fetch -> %s: %dx%d px at %g m/px, zoom %d, %d images (%d requests of which "
          "%d retries, %d from the cache), %.1f %% valid%s" % (
              args.out, w, h, result.resolution, info["zoom"], info["tiles"],
              client.stats["requests"], client.stats["retries"], client.stats["cached"],
              100.0 * result.valid.mean(),
              ", road %.1f %%" % (100.0 * road.mean()) if road is not None else ""))
