"""Loads satloc._sim, the C++ renderer, wherever the build put it.

In a catkin devel space the module sits beside the generated package shim and imports as
``satloc._sim``. When the sources are used directly (``PYTHONPATH=src``, as the pytest
tier does) the package found first is ``src/satloc``, which holds no binary, so the
module is looked up in the usual build folders, or in ``SATLOC_SIM_MODULE`` (a file or a
folder).
"""
import glob
import importlib.machinery
import importlib.util
import os
import sys

_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def _candidates():
    env = os.environ.get('SATLOC_SIM_MODULE')
    if env:
        yield from glob.glob(os.path.join(env, '_sim*.so')) if os.path.isdir(env) else [env]
    for entry in sys.path:
        yield from glob.glob(os.path.join(entry, 'satloc', '_sim*.so'))
    yield from glob.glob(os.path.join(_REPO, 'build', 'ws', 'devel', 'lib', 'python3', 'dist-packages',
                                      'satloc', '_sim*.so'))


def load():
    """Returns the _sim module; raises ImportError with a hint when it is not built."""
    try:
        from satloc import _sim  # noqa: F401 (devel space or installed)
        return _sim
    except ImportError:
        pass
    tried = []
    for path in _candidates():
        tried.append(path)
        loader = importlib.machinery.ExtensionFileLoader('satloc._sim', path)
        spec = importlib.util.spec_from_file_location('satloc._sim', path, loader=loader)
        try:
            module = importlib.util.module_from_spec(spec)
            loader.exec_module(module)
        except ImportError:
            continue
        sys.modules['satloc._sim'] = module
        return module
    raise ImportError('the simulator renderer satloc._sim is not built (make build); looked in: '
                      + (', '.join(tried) or 'sys.path and build/ws/devel'))
