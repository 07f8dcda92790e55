"""Let the end-to-end tests import their helpers (graph_helpers) beside them."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).parent))
