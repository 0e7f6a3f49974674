"""Suite-wide pytest setup: the emulator's fixtures (``emulator_factory``) for every test folder."""

pytest_plugins = ["sim.pytest_plugin"]
