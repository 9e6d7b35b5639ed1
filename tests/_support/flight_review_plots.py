"""Run PX4 Flight Review's own plot generation on a ULog, offline (no tests here).

``python tests/_support/flight_review_plots.py LOG.ulg`` prints one JSON object: the titles of
the plots Flight Review drew and everything it printed or logged. It runs in its own process
because Flight Review's modules have flat names (``config``, ``helper``, ``plotting``) that must
not shadow anything in the test process.

What is stubbed, and only that: the downloads (airframe names, default parameters, PX4 release
list, event definitions: ``helper.download_file_maybe`` answers "no file", as Flight Review does
when offline) and the Bokeh server session (a document with an empty request), which
``generate_plots`` reads for the user agent. The plots themselves are Flight Review's code,
vendored unmodified under third_party/flight_review (see its README).
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

PLOT_APP = Path(__file__).resolve().parents[2] / "third_party/flight_review/app/plot_app"


def _offline(filename: str, url: str) -> int:
    return 0  # Flight Review's "download failed": it then does without the file


def generate(log_path: str) -> dict[str, Any]:
    sys.path.insert(0, str(PLOT_APP))
    out = io.StringIO()
    handler = logging.StreamHandler(out)
    logging.getLogger().addHandler(handler)
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        import events
        import helper
        from bokeh.document import Document
        from bokeh.io import curdoc

        helper.download_file_maybe = _offline
        events.download_file_maybe = _offline
        from configured_plots import generate_plots
        from db_entry import DBData
        from pyulog.px4 import PX4ULog

        doc = Document()
        # generate_plots reads the requesting browser's User-Agent from the server session.
        doc._session_context = lambda: SimpleNamespace(  # type: ignore[assignment]
            request=SimpleNamespace(headers={}, arguments={})
        )
        curdoc_module = sys.modules["bokeh.io.doc"]
        curdoc_module.curdoc = lambda: doc  # type: ignore[attr-defined]
        for name in ("configured_plots", "plotted_tables", "plotting", "helper"):
            mod = sys.modules.get(name)
            if mod is not None and hasattr(mod, "curdoc"):
                mod.curdoc = lambda: doc  # type: ignore[attr-defined]
        assert curdoc() is not None
        ulog = helper.load_ulog_file(log_path)
        px4_ulog = PX4ULog(ulog)
        px4_ulog.add_roll_pitch_yaw()
        generate_plots(ulog, px4_ulog, DBData(), None, "3d", "pid")
        titles = [p["title"] for p in doc.template_variables["plots"]]
    logging.getLogger().removeHandler(handler)
    return {"titles": titles, "output": out.getvalue()}


if __name__ == "__main__":
    print(json.dumps(generate(sys.argv[1])))
