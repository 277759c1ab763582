"""The dataset's writers (drive.bag and gt_disparity/) in a process of their own.

rosbag serializes and lz4-compresses in Python, and its compressor holds the GIL while it
runs, so on a thread of the simulating process it made the renderer's thread wait for the
GIL at each frame and left the cores idle. In another process it only competes for a core.
Jobs run in the order they were submitted, so the bag is the same as one written inline.
"""
import multiprocessing
import pickle

from satloc.sim import output


def _picklable(error):
    try:
        pickle.dumps(error)
        return error
    except Exception:  # noqa: B902 (any unpicklable exception is reported by its text)
        return RuntimeError('%s: %s' % (type(error).__name__, error))


def _serve(conn, bag_args, bag_kwargs):
    """The writer process: a BagWriter and the jobs of the pipe, until None."""
    error, bag = None, None
    try:
        bag = output.BagWriter(*bag_args, **bag_kwargs)
    except BaseException as e:  # noqa: B902 (reported to the parent)
        error = e
        conn.send(('error', _picklable(e)))
    while True:
        job = conn.recv()
        if job is None:
            break
        if error is not None:
            continue
        name, args = job
        try:
            if name == 'gt_disparity':
                output.write_gt_disparity(*args)
            else:
                getattr(bag, name)(*args)
        except BaseException as e:  # noqa: B902 (reported to the parent)
            error = e
            conn.send(('error', _picklable(e)))
    try:
        if bag is not None:
            bag.close()
    except BaseException as e:  # noqa: B902 (reported to the parent)
        if error is None:
            error = e
            conn.send(('error', _picklable(e)))
    conn.send(('done', None))


class WriterProcess:
    """Writes the bag (BagWriter(*bag_args, **bag_kwargs)) and the gt_disparity files in a
    child process. submit('write_frame', t, left, right) calls that BagWriter method there,
    submit('gt_disparity', ...) calls output.write_gt_disparity; the first error is raised
    again here (at a later submit, or at close)."""

    def __init__(self, bag_args, bag_kwargs=None):
        # spawn, not fork: the parent has the renderer's threads, which a fork would copy
        # in whatever state (locks) they are.
        ctx = multiprocessing.get_context('spawn')
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, tuple(bag_args), dict(bag_kwargs or {})),
                                 name='satloc-sim-writer', daemon=True)
        self._proc.start()
        child.close()
        self._error = None
        self._done = False

    def _receive(self):
        try:
            kind, error = self._conn.recv()
        except EOFError:
            kind, error = 'done', OSError('the dataset writer process ended unexpectedly (exit code %s)'
                                          % self._proc.exitcode)
            self._done = True
        if kind == 'done':
            self._done = True
        if error is not None and self._error is None:
            self._error = error

    def submit(self, name, *args):
        while not self._done and self._conn.poll():
            self._receive()
        if self._error is not None:
            raise self._error
        try:
            self._conn.send((name, args))
        except (BrokenPipeError, ConnectionResetError):
            self._receive()
            raise self._error or OSError('the dataset writer process ended unexpectedly')

    def close(self, check=True):
        """Waits until every submitted job is written and the bag is closed; with `check`,
        raises the first error."""
        if not self._done:
            try:
                self._conn.send(None)
            except (BrokenPipeError, ConnectionResetError):
                pass
            while not self._done:
                self._receive()
        self._proc.join()
        self._conn.close()
        if check and self._error is not None:
            raise self._error
