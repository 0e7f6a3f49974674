"""Suite-wide pytest setup: the emulator's fixtures (``emulator_factory``) for every test folder.

Property tests draw fresh examples on a developer's machine, where finding a new counter-example is
the point; under CI they run derandomized, so whether a run passes never depends on a random draw.
"""

import os

from hypothesis import settings

pytest_plugins = ["sim.pytest_plugin"]

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
