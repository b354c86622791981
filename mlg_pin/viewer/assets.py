"""What the offline pages are made of: their own HTML templates, CSS and JavaScript
(``mlg_pin/viewer/static/``, package data) and the third-party scripts inlined beside them
(meshcat's three.js viewer from the meshcat wheel, a partial plotly.js bundle kept in
``static/``), all read at build time so that a page needs no network.

A template's ``${name}`` fields are filled by ``string.Template``: the values go in as they are,
nothing in them is evaluated, and the caller escapes what is neither markup nor script (titles,
file names: ``html.escape``; JSON: ``script_json``)."""
from __future__ import annotations

import json
import os
import string
from importlib import resources


def static_text(name: str) -> str:
    """The text of ``static/<name>`` (a file shipped in the package)."""
    return (resources.files(__package__) / "static" / name).read_text(encoding="utf-8")


def fill(template: str, **values: str) -> str:
    """The HTML template ``static/<template>`` with every ``${name}`` replaced by ``values[name]``
    (a field without a value is a KeyError: a template and its caller agree on the fields)."""
    return string.Template(static_text(template)).substitute(values)


def script_json(value) -> str:
    """``value`` as JSON that can sit inside ``<script type='application/json'>``: no ``</`` in
    it (which would end the script element), no NaN (which JSON.parse refuses)."""
    return json.dumps(value, allow_nan=False, default=float).replace("</", "<\\/")


def meshcat_js() -> str:
    """meshcat's viewer (three.js included), the copy the meshcat wheel ships."""
    from meshcat.servers.zmqserver import VIEWER_ROOT
    with open(os.path.join(VIEWER_ROOT, "main.min.js"), encoding="utf-8") as f:
        return f.read()


#: the plotly.js the branch page inlines: a partial bundle, since the page draws scatter traces
#: only (lines, markers, text; shapes, annotations and legends are plotly's core).  The "basic"
#: bundle (scatter, bar, pie: npm's plotly.js-basic-dist-min, MIT, ``plotly-basic.LICENSE.txt``)
#: is 1.2 MB where the full one the plotly wheel ships is 4.8 MB; it is the same plotly.js
#: version as the wheel's (a test compares their headers)
PLOTLY_BUNDLE = "plotly-basic.min.js"


def plotly_js() -> str:
    """plotly.js for the branch page (``PLOTLY_BUNDLE``)."""
    return static_text(PLOTLY_BUNDLE)
