"""`needs_sim`, the marker of the tests that need the C++ renderer satloc._sim (built by
`make build`). Outside `make test` they skip, naming why, where the module is not built;
under `make test` (SATLOC_STRICT_TESTS=1) the renderer is always built, so its absence fails
them instead of skipping them."""
import os
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO, 'src'))

from satloc.sim import native  # noqa: E402

try:
    native.load()
    WHY_NO_SIM = None
except ImportError as e:
    WHY_NO_SIM = str(e)
needs_sim = pytest.mark.skipif(WHY_NO_SIM is not None and not os.environ.get('SATLOC_STRICT_TESTS'),
                               reason=str(WHY_NO_SIM))
