"""A careful image downloader: disk cache, retries with backoff, rate limit, validation.

Security rules (issue 11): HTTPS with the default SSL context (certificates and host
names checked); plain http only for 127.0.0.1/localhost or with ``insecure_http``.
The API key never leaves the request: cache keys hash the URL with every key-like
query parameter removed, and every message shows the URL with those parameters
redacted. Cache file names are the hash alone, so no server-provided name can
reach the file system. A body is written to a temporary file in the cache folder,
decoded there with GDAL under a size limit, and renamed into the cache only when it
is a complete image of the expected size; nothing else is ever cached.
"""
import hashlib
import http.client
import os
import socket
import ssl
import tempfile
import time
import urllib.error
import urllib.parse
import urllib.request
import warnings

from satloc.mapbundle import BundleError, open_raster, raster_to_rgb

#: Query parameters that carry credentials; removed from cache keys, redacted in messages.
SECRET_PARAMS = ("key", "apikey", "api_key", "access_token", "token", "signature")
LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")
MAX_BODY_BYTES = 32 * 1024 * 1024
MAX_IMAGE_SIDE = 4096


class FetchError(Exception):
    """A download failed for a reason worth telling the user (the URL in it is redacted)."""


class TileMissing(FetchError):
    """The server answered 404: it has no image there."""


class _Retryable(Exception):
    """A transient failure (5xx, 429, timeout, connection error, truncated body)."""


def _split_query(url):
    parts = urllib.parse.urlsplit(url)
    return parts, urllib.parse.parse_qsl(parts.query, keep_blank_values=True)


def scrub(text, secrets):
    """``text`` with every literal secret replaced (a key placed in a URL path, say)."""
    for secret in secrets:
        if secret:
            text = text.replace(secret, "REDACTED")
    return text


def redact(url):
    """The URL with the values of credential parameters replaced by 'REDACTED'."""
    parts, query = _split_query(url)
    if not any(k.lower() in SECRET_PARAMS for k, _ in query):
        return url
    query = [(k, "REDACTED" if k.lower() in SECRET_PARAMS else v) for k, v in query]
    return urllib.parse.urlunsplit(parts._replace(query=urllib.parse.urlencode(query, safe="|,:")))


def cache_key(url, secrets=()):
    """SHA-256 of the URL without its credential parameters (the key never reaches the cache)."""
    parts, query = _split_query(scrub(url, secrets))
    query = [(k, v) for k, v in query if k.lower() not in SECRET_PARAMS]
    bare = urllib.parse.urlunsplit(parts._replace(query=urllib.parse.urlencode(query)))
    return hashlib.sha256(bare.encode("utf-8")).hexdigest()


def default_cache_dir():
    return os.environ.get("SATLOC_CACHE") or os.path.join(os.path.expanduser("~"), ".cache",
                                                          "satloc", "tiles")


class WrongImage(ValueError):
    """A decodable header with the wrong size or over the size limit (retrying cannot help)."""


def decode_image(path, what, expect_size=None):
    """Decode an image file with GDAL: HxWx3 RGB and validity.

    The size is checked from the header before any pixel is decoded (a decompression
    bomb is refused there); a body that does not decode raises ValueError.
    """
    try:
        ds = open_raster(path, what, max_side=MAX_IMAGE_SIDE)
    except BundleError as e:
        raise (WrongImage if "over the limit" in str(e) else ValueError)(str(e))
    size = (ds.RasterXSize, ds.RasterYSize)
    if expect_size is not None and size != tuple(expect_size):
        raise WrongImage("image is %dx%d px, expected %dx%d" % (size + tuple(expect_size)))
    try:
        return raster_to_rgb(ds, path, what)
    except BundleError as e:
        raise ValueError(str(e))


class ImageClient:
    """Fetches images over HTTP(S) through a disk cache.

    ``stats`` counts network requests, cache hits and retries (tests read it).
    """

    def __init__(self, cache_dir=None, rate=4.0, retries=4, backoff_s=0.5, timeout_s=20.0,
                 insecure_http=False, secrets=(), user_agent="satloc-maps/1.0"):
        self.cache_dir = os.path.abspath(cache_dir or default_cache_dir())
        self.min_interval = 1.0 / rate if rate and rate > 0 else 0.0
        self.retries, self.backoff_s, self.timeout_s = int(retries), float(backoff_s), timeout_s
        self.insecure_http = insecure_http
        self.secrets = tuple(s for s in secrets if s)
        self.user_agent = user_agent
        self.ssl_context = ssl.create_default_context()
        client = self

        class CheckedRedirect(urllib.request.HTTPRedirectHandler):
            """Follows a redirect only to a URL the scheme rules allow (no https -> http)."""

            def redirect_request(self, req, fp, code, msg, headers, newurl):
                try:
                    client._check_scheme(newurl)
                except FetchError as e:
                    raise FetchError("%s: redirected to %s" % (redact(req.full_url), e))
                return super().redirect_request(req, fp, code, msg, headers, newurl)

        self._opener = urllib.request.build_opener(
            urllib.request.HTTPSHandler(context=self.ssl_context), CheckedRedirect)
        self.stats = {"requests": 0, "cached": 0, "retries": 0}
        self._last_request = 0.0
        self._warned_http = False
        try:
            os.makedirs(self.cache_dir, exist_ok=True)
        except OSError as e:
            raise FetchError("%s: cannot create the tile cache folder (%s)"
                             % (self.cache_dir, e.strerror))

    # -------------------------------------------------------------- public
    def get_image(self, url, expect_size=None):
        """RGB image (HxWx3 uint8) and validity mask at ``url``, from the cache when there."""
        try:
            self._check_scheme(url)
            key = cache_key(url, self.secrets)
            path = os.path.join(self.cache_dir, key[:2], key + ".img")
            if os.path.isfile(path):
                try:
                    image = decode_image(path, "cached tile", expect_size)
                    self.stats["cached"] += 1
                    return image
                except ValueError:
                    os.remove(path)          # a damaged cache entry is fetched again
            return self._download(url, path, expect_size)
        except FetchError as e:
            raise type(e)(scrub(str(e), self.secrets)) from None

    # -------------------------------------------------------------- internals
    def _check_scheme(self, url):
        parts = urllib.parse.urlsplit(url)
        if parts.scheme == "https":
            return
        if parts.scheme != "http":
            raise FetchError("%s: only https:// (or http:// to localhost) URLs are allowed"
                             % redact(url))
        if parts.hostname in LOCAL_HOSTS:
            return
        if not self.insecure_http:
            raise FetchError("%s: plain http to a remote host is refused (use https, or "
                             "--insecure-http if you must)" % redact(url))
        if not self._warned_http:
            warnings.warn("fetching over plain http from %s: the traffic (and any key in it) "
                          "is not encrypted" % parts.hostname)
            self._warned_http = True

    def _wait_rate(self):
        delay = self._last_request + self.min_interval - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        self._last_request = time.monotonic()

    def _download(self, url, path, expect_size):
        last = None
        for attempt in range(self.retries + 1):
            if attempt:
                self.stats["retries"] += 1
                time.sleep(self.backoff_s * 2 ** (attempt - 1))
            try:
                return self._attempt(url, path, expect_size)
            except _Retryable as e:
                last = e
        raise FetchError("%s: %s (gave up after %d attempts)" % (redact(url), last,
                                                                 self.retries + 1))

    def _open(self, url):
        self._wait_rate()
        self.stats["requests"] += 1
        req = urllib.request.Request(url, headers={"User-Agent": self.user_agent,
                                                   "Accept": "image/*"})
        try:
            return self._opener.open(req, timeout=self.timeout_s)
        except urllib.error.HTTPError as e:
            e.close()
            if e.code == 404:
                raise TileMissing("%s: not found (HTTP 404)" % redact(url))
            if e.code >= 500 or e.code == 429:
                raise _Retryable("server error HTTP %d %s" % (e.code, e.reason))
            raise FetchError("%s: refused with HTTP %d %s%s" % (
                redact(url), e.code, e.reason,
                " (is the API key valid?)" if e.code in (401, 403) else ""))
        except urllib.error.URLError as e:
            reason = e.reason
            if isinstance(reason, ssl.SSLError):
                raise FetchError("%s: TLS failure (%s)" % (redact(url), reason))
            if isinstance(reason, ConnectionRefusedError):
                raise _Retryable("connection refused (is the server down?)")
            if isinstance(reason, (socket.timeout, TimeoutError)):
                raise _Retryable("timed out after %g s" % self.timeout_s)
            raise _Retryable("cannot connect (%s)" % reason)
        except (socket.timeout, TimeoutError):
            raise _Retryable("timed out after %g s" % self.timeout_s)
        except (ConnectionError, OSError, http.client.HTTPException) as e:
            raise _Retryable("connection error (%s)" % e.__class__.__name__)

    def _read_body(self, resp, url):
        ctype = resp.headers.get("Content-Type", "")
        if not ctype.lower().startswith("image/"):
            raise FetchError("%s: the server sent %s, not an image (an error page?)"
                             % (redact(url), ctype or "no content type"))
        length = resp.headers.get("Content-Length")
        try:
            body = resp.read(MAX_BODY_BYTES + 1)
        except (socket.timeout, TimeoutError):
            raise _Retryable("timed out reading the body after %g s" % self.timeout_s)
        except (ConnectionError, OSError, ValueError, http.client.HTTPException) as e:
            # IncompleteRead (a body cut short) lands here too.
            raise _Retryable("connection lost while reading (%s)" % e.__class__.__name__)
        if len(body) > MAX_BODY_BYTES:
            raise FetchError("%s: body over %d bytes, refused" % (redact(url), MAX_BODY_BYTES))
        if length is not None and length.isdigit() and len(body) != int(length):
            raise _Retryable("truncated body (%d of %s bytes)" % (len(body), length))
        return body

    def _attempt(self, url, path, expect_size):
        resp = self._open(url)
        try:
            body = self._read_body(resp, url)
        finally:
            resp.close()
        folder = os.path.dirname(path)
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".part-", dir=folder)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(body)
            try:
                image = decode_image(tmp, "downloaded tile", expect_size)
            except WrongImage as e:
                raise FetchError("%s: %s" % (redact(url), str(e).replace(tmp + ": ", "")))
            except ValueError as e:
                # A truncated or damaged image is worth one more try; it is never cached.
                raise _Retryable("not a complete image (%s)" % str(e).replace(tmp + ": ", ""))
            os.replace(tmp, path)
            return image
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
