"""``maps fetch``: satellite and road-map imagery of an area from the network, as a map bundle.

Two sources (DESIGN §5):

* ``--source xyz --url 'https://tiles.example/{z}/{x}/{y}.png'`` -- any XYZ / WMTS-style
  server on the Web Mercator grid (``{s}`` picks a subdomain from ``--subdomains``,
  ``{key}`` is replaced by the key). ``--road-url`` adds a road-map layer from a second
  template (roads dark on light). The tile mosaic is georeferenced in EPSG:3857 and
  resampled onto the ENU grid (:mod:`satloc.fetch.xyz`).
* ``--source google`` -- the Google Static Maps API (key required): overlapping 640x640
  satellite patches and road-map patches in the paper's style, stitched with
  ``satloc.stitch`` (:mod:`satloc.fetch.google`). ``--url`` overrides the endpoint.

The box is ``--bbox LAT0 LON0 LAT1 LON1`` (south-west, north-east) or ``--centre LAT LON
--size-m W H``; ``geo_origin`` is its centre. ``--zoom Z`` fixes the zoom (the bundle's
resolution is then the zoom's ground resolution at the centre), ``--resolution R`` picks
the smallest zoom at least that fine over the whole box and resamples to R.

A 404 stops the run by default (``--missing fail``); ``--missing unknown`` leaves that
tile's pixels unknown (transparent in satellite.png, never road). 5xx, 429, time-outs,
connection errors and truncated images are retried with exponential backoff
(``--retries``, ``--backoff``); other 4xx answers, HTML pages and wrong-sized images
stop the run with a message naming the (key-redacted) URL. Downloads go through the
disk cache (``--cache``, default ``$SATLOC_CACHE`` or ``~/.cache/satloc/tiles``), so an
interrupted run resumes without fetching a cached tile again.
"""
from satloc.fetch.client import FetchError, ImageClient, TileMissing  # noqa: F401
from satloc.fetch.cli import add_arguments, run  # noqa: F401
