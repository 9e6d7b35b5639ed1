"""Shared test support (no tests here), imported as ``_support.<module>``: pytest puts
``tests/`` on ``sys.path`` (``pythonpath`` in pyproject.toml); benchmarks insert it themselves.

- ``waiting``: poll until a condition holds, failing with a message naming what was awaited.
- ``ports``: free loopback TCP/UDP ports.
- ``px4_peers``: a PX4-like MAVLink peer over real UDP (``FakeVehicle``) and a socket-less feed
  of real MAVLink messages (``SyntheticFeed``).
- ``gcs_server``: the ground-station app under a real uvicorn on a free port.
- ``sim_flight``: ``voliro-sim run`` as a subprocess and a recorded flight through the API.
- ``browser_stack``: both services as subprocesses and Debian's Chromium through Playwright.
"""
