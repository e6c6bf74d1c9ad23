"""Sliders for the co-design chapter: a static HTML/JS one and a live ipywidgets one.

* :func:`static_slider_html` writes a self-contained ``<input type="range">``
  that swaps pre-rendered images (base64 PNG data URIs) and a text readout.
  It needs no kernel and no network, so it works in the rendered book.  It
  follows the contract of ``tests/browser_check.py``: the range input carries
  ``data-biped-slider="KEY"``; every ``<img>`` and the readout carry
  ``data-biped-output="KEY"``.
* :class:`biped.codesign.LiveCodesign` (built on this module's
  :func:`figure_to_data_uri` only for its static snapshot) re-solves the step
  problem when an ipywidgets slider moves.
"""

from __future__ import annotations

import base64
import html
import io
import json
import re
from typing import Any, Sequence

__all__ = ["figure_to_data_uri", "static_slider_html"]

_KEY = re.compile(r"^[A-Za-z][A-Za-z0-9_-]{0,40}$")


def figure_to_data_uri(fig: Any, *, dpi: float = 72) -> str:
    """A matplotlib figure as a ``data:image/png;base64,...`` URI.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    dpi : float
        Resolution of the PNG; small values keep the page light.

    Returns
    -------
    str
    """
    buf = io.BytesIO()
    # Fixed metadata: the same figure gives the same bytes (deterministic notebook output).
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def static_slider_html(
    key: str,
    frames: Sequence[Sequence[str]],
    readouts: Sequence[str],
    *,
    labels: Sequence[str] | None = None,
    initial: int = 0,
    title: str = "",
    image_width: int | None = None,
) -> str:
    """Self-contained HTML for a slider over pre-rendered frames.

    Parameters
    ----------
    key : str
        Unique name on the page (letters, digits, ``_``, ``-``; starts with a
        letter); used in ``data-biped-slider``/``data-biped-output`` and in
        the element ids.
    frames : sequence of sequences of str, shape (n_frames, n_images)
        For each slider position, the ``src`` of every image (data URIs, so
        the page works offline).
    readouts : sequence of str, length n_frames
        Text shown for each position (e.g. ``"l_t/l_f = 1.00, cost 123.4"``).
    labels : sequence of str, optional
        ``alt`` text of the images (one per image).
    initial : int
        Starting position.
    title : str
        Caption shown before the slider.
    image_width : int, optional
        CSS width of each image [px].

    Returns
    -------
    str
        HTML with one inline ``<script>``; no external resource.

    Examples
    --------
    >>> s = static_slider_html("demo", [["data:,a"], ["data:,b"]], ["one", "two"])
    >>> 'data-biped-slider="demo"' in s and 'max="1"' in s
    True
    """
    if not isinstance(key, str) or not _KEY.match(key):
        raise ValueError(f"slider key must be a letter followed by letters, digits, '_' or '-', got {key!r}")
    frames = [list(f) for f in frames]
    readouts = [str(r) for r in readouts]
    n = len(frames)
    if n < 2:
        raise ValueError(f"a slider needs at least 2 frames, got {n}")
    if len(readouts) != n:
        raise ValueError(f"need one readout per frame: {n} frames, {len(readouts)} readouts")
    n_img = len(frames[0])
    if n_img < 1 or any(len(f) != n_img for f in frames):
        raise ValueError(f"every frame needs the same number (>= 1) of images, got {[len(f) for f in frames]}")
    if not isinstance(initial, int) or not 0 <= initial < n:
        raise ValueError(f"initial frame must be an integer in [0, {n - 1}], got {initial!r}")
    labels = list(labels) if labels is not None else [f"{key} {j + 1}" for j in range(n_img)]
    if len(labels) != n_img:
        raise ValueError(f"need one label per image: {n_img} images, {len(labels)} labels")
    style = f' style="width:{int(image_width)}px;max-width:100%"' if image_width else ' style="max-width:100%"'
    k = html.escape(key)
    imgs = "\n".join(
        f'  <img data-biped-output="{k}" data-biped-image="{j}" alt="{html.escape(labels[j])}"'
        f' src="{html.escape(frames[initial][j])}"{style}>'
        for j in range(n_img)
    )
    caption = f'  <strong>{html.escape(title)}</strong><br>\n' if title else ""
    data = json.dumps({"frames": frames, "readouts": readouts})
    return f"""<div class="biped-static-slider" id="biped-slider-{k}">
{caption}  <input type="range" data-biped-slider="{k}" min="0" max="{n - 1}" step="1" value="{initial}" style="width:60%;vertical-align:middle" aria-label="{html.escape(title or key)}">
  <span data-biped-output="{k}" style="font-family:monospace;margin-left:1em">{html.escape(readouts[initial])}</span>
  <div>
{imgs}
  </div>
  <script type="application/json" id="biped-slider-data-{k}">{_script_safe(data)}</script>
  <script>
  (function () {{
    var root = document.getElementById("biped-slider-{k}");
    var data = JSON.parse(document.getElementById("biped-slider-data-{k}").textContent);
    var slider = root.querySelector("input[data-biped-slider]");
    var imgs = root.querySelectorAll("img[data-biped-output]");
    var readout = root.querySelector("span[data-biped-output]");
    function show() {{
      var i = Math.max(0, Math.min(data.frames.length - 1, parseInt(slider.value, 10) || 0));
      for (var j = 0; j < imgs.length; j++) {{ imgs[j].src = data.frames[i][j]; }}
      readout.textContent = data.readouts[i];
    }}
    slider.addEventListener("input", show);
    slider.addEventListener("change", show);
  }})();
  </script>
</div>"""


def _script_safe(text: str) -> str:
    """JSON that cannot close the ``<script>`` element it sits in."""
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
