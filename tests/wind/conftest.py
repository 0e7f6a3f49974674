"""The wind tests' shared helpers (wind_data.py) importable by name, as the other folders do."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
