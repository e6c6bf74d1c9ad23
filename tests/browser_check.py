"""Check built book pages in a real browser (Debian chromium through Playwright).

Used by ``tests/test_book_browser.py`` (every page of ``_toc.yml``) and tested
itself on generated fixture pages by ``tests/test_browser_check.py``.

What :func:`check_page` requires of a page
-----------------------------------------
1. The page itself answers HTTP 200, and no resource it requests fails (HTTP
   status >= 400 or a network error).
2. **No request leaves 127.0.0.1.** Every request is recorded; one to any other
   host is aborted (it never reaches the network) and reported.
3. No console error and no uncaught JavaScript exception.
4. Every ``<img>`` has loaded (``complete`` and ``naturalWidth > 0``).
5. MathJax has typeset every equation: when the page has math (Sphinx's
   ``.math`` elements) MathJax must be loaded; the checker waits for
   ``MathJax.startup.promise``; then every ``.math`` element holds an
   ``mjx-container``, there is no ``mjx-merror``/``merror`` node, and no text
   node outside code (``pre``, ``code``, ``script``, ``style``, ``textarea``,
   MathJax's own output) still contains ``\\(``, ``\\)``, ``\\[``, ``\\]`` or
   ``$$``.
6. Every embedded matplotlib animation (``Animation.to_jshtml()``, the
   ``div.animation`` it writes) advances: pressing "Next frame" changes the
   frame ``<img>`` and the slider value, and pressing "Play" changes the frame
   again within two seconds.
7. Every static slider changes its outputs (contract below).

Contract for chapter authors: static sliders
--------------------------------------------
A static (kernel-free) slider is an HTML output with

* ``<input type="range" data-biped-slider="KEY" min=.. max=.. step=.. value=..>``;
* at least one ``<img data-biped-output="KEY">`` (the figure for the value);
* at least one other element ``data-biped-output="KEY"``, e.g. a ``<span>``,
  whose text is a readout of the value (``"l_f = 0.40 m"``);
* an ``input`` event handler that, synchronously or within two seconds, sets
  the image ``src`` (e.g. to one of several pre-rendered base64 PNG frames)
  and the readout text for the new value: at least one of the slider's images
  and at least one of its readouts must change.

``biped.widgets`` writes exactly this (``data-biped-slider``/``data-biped-output``).

``KEY`` is unique on the page. The checker moves each slider to a different
value (its max, or its min when it already is at max), dispatches ``input``
and ``change`` events and requires both outputs to change. A minimal example,
written by a notebook cell with ``IPython.display.HTML``::

    <input type="range" data-biped-slider="ratio" min="0" max="2" value="0"
           oninput="var i=+this.value;
             document.querySelector('img[data-biped-output=ratio]').src=F[i];
             document.querySelector('span[data-biped-output=ratio]').textContent=L[i];">
    <span data-biped-output="ratio">l_f/l_t = 0.80</span>
    <img data-biped-output="ratio" src="data:image/png;base64,...">
    <script>var F=[...data URIs...], L=["l_f/l_t = 0.80", ...];</script>

(Use unique variable names per slider, e.g. suffixed with ``KEY``.)

Animations need nothing special: ``HTML(anim.to_jshtml())`` or
``rcParams["animation.html"] = "jshtml"``. Do not use ``to_html5_video`` (no
ffmpeg here) and do not load anything from the internet: images must be inline
or part of the build, and scripts must be vendored (see ``_config.yml``).
"""

from __future__ import annotations

import contextlib
import functools
import http.server
import threading
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import urlsplit

import yaml

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-gpu",
    "--no-first-run",
]
LOCAL_HOSTS = {"127.0.0.1"}
#: Milliseconds to wait for loads, MathJax and widget reactions.
TIMEOUT_MS = 30_000


# --------------------------------------------------------------------- pages
def pages_from_toc(toc: Path) -> list[str]:
    """Docnames of every page of a ``jb-book`` ``_toc.yml``, in book order.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "_toc.yml").write_text(
    ...     "format: jb-book\\nroot: book/intro\\nparts:\\n"
    ...     "  - caption: A\\n    chapters:\\n      - file: book/a.ipynb\\n"
    ...     "        sections:\\n          - file: book/b\\n")
    >>> pages_from_toc(d / "_toc.yml")
    ['book/intro', 'book/a', 'book/b']
    """
    data = yaml.safe_load(Path(toc).read_text(encoding="utf8"))
    out: list[str] = []

    def strip(f: str) -> str:
        for ext in (".ipynb", ".md", ".rst"):
            if f.endswith(ext):
                return f[: -len(ext)]
        return f

    def walk(entries):
        for e in entries or []:
            if "file" in e:
                out.append(strip(e["file"]))
            for key in ("sections", "chapters"):
                walk(e.get(key))
            for part in e.get("parts", []) or []:
                walk(part.get("chapters"))

    out.append(strip(data["root"]))
    for part in data.get("parts", []) or []:
        walk(part.get("chapters"))
    walk(data.get("chapters"))
    walk(data.get("sections"))
    return out


# -------------------------------------------------------------------- server
class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):  # noqa: A002 - stdlib signature
        pass


@contextlib.contextmanager
def serve(directory: Path) -> Iterator[str]:
    """Serve *directory* on 127.0.0.1 (a free port) in a thread; yield the base URL."""
    handler = functools.partial(_QuietHandler, directory=str(directory))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    httpd.daemon_threads = True
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join(timeout=5)


def launch(playwright):
    """Launch Debian's chromium headless with the project's flags."""
    return playwright.chromium.launch(
        executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True
    )


# ------------------------------------------------------------------- checks
_JS_IMAGES = """() => Array.from(document.images)
    .filter(i => !(i.complete && i.naturalWidth > 0))
    .map(i => (i.getAttribute('src') || '(no src)').slice(0, 120))"""

_JS_MATH = r"""() => {
  const problems = [];
  const math = Array.from(document.querySelectorAll('.math'));
  if (math.length && !window.MathJax) problems.push('page has math but MathJax is not loaded');
  for (const el of math) {
    if (!el.querySelector('mjx-container')) {
      problems.push('equation not typeset: ' + el.textContent.trim().slice(0, 80));
    }
  }
  for (const el of document.querySelectorAll('mjx-merror, merror')) {
    const c = el.closest('mjx-container');
    const tex = c && c.parentElement ? c.parentElement.textContent : el.textContent;
    problems.push('MathJax error: ' + (el.getAttribute('data-mjx-error') || '') +
                  ' in: ' + (tex || '').trim().slice(0, 80));
  }
  const skip = 'pre, code, script, style, textarea, mjx-container, .highlight, .mjx-copytex';
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  const raw = /\\\(|\\\)|\\\[|\\\]|\$\$/;
  let n;
  while ((n = walker.nextNode())) {
    const p = n.parentElement;
    if (!p || p.closest(skip)) continue;
    if (raw.test(n.nodeValue)) {
      problems.push('raw TeX left in text: ' + n.nodeValue.trim().slice(0, 80));
    }
  }
  return problems;
}"""

_JS_ANIMATIONS = """async () => {
  const sleep = ms => new Promise(r => setTimeout(r, ms));
  const problems = [];
  const anims = Array.from(document.querySelectorAll('div.animation'));
  for (const [k, a] of anims.entries()) {
    const img = a.querySelector('img');
    const slider = a.querySelector('input[type=range]');
    const btn = t => a.querySelector(`button[title="${t}"]`);
    const name = `animation ${k + 1}`;
    if (!img || !slider || !btn('Next frame') || !btn('Play')) {
      problems.push(`${name}: not a to_jshtml animation (img, slider, buttons missing)`);
      continue;
    }
    if (+slider.max < 1) { problems.push(`${name}: has a single frame`); continue; }
    const src0 = img.src, v0 = slider.value;
    btn('Next frame').click();
    await sleep(200);
    if (img.src === src0) problems.push(`${name}: "Next frame" did not change the image`);
    if (slider.value === v0) problems.push(`${name}: "Next frame" did not move the slider`);
    const src1 = img.src;
    btn('Play').click();
    let moved = false;
    for (let i = 0; i < 40 && !moved; i++) { await sleep(50); moved = img.src !== src1; }
    if (btn('Pause')) btn('Pause').click();
    if (!moved) problems.push(`${name}: "Play" did not advance the frames`);
  }
  return problems;
}"""

_JS_SLIDERS = """async () => {
  const sleep = ms => new Promise(r => setTimeout(r, ms));
  const problems = [];
  for (const s of document.querySelectorAll('input[type=range][data-biped-slider]')) {
    const key = s.dataset.bipedSlider;
    const name = `slider "${key}"`;
    const outs = Array.from(document.querySelectorAll('[data-biped-output]'))
                      .filter(e => e.dataset.bipedOutput === key);
    const imgs = outs.filter(e => e.tagName === 'IMG');
    const texts = outs.filter(e => e.tagName !== 'IMG');
    if (!imgs.length) problems.push(`${name}: no <img data-biped-output="${key}">`);
    if (!texts.length) problems.push(`${name}: no text readout data-biped-output="${key}"`);
    if (!imgs.length || !texts.length) continue;
    const before = [imgs.map(i => i.src), texts.map(t => t.textContent)];
    const max = s.max === '' ? 100 : +s.max, min = s.min === '' ? 0 : +s.min;
    s.value = String(+s.value === max ? min : max);
    s.dispatchEvent(new Event('input', {bubbles: true}));
    s.dispatchEvent(new Event('change', {bubbles: true}));
    let imgOk = false, textOk = false;
    for (let i = 0; i < 40 && !(imgOk && textOk); i++) {
      imgOk = imgs.some((im, j) => im.src !== before[0][j]);
      textOk = texts.some((t, j) => t.textContent !== before[1][j]);
      if (!(imgOk && textOk)) await sleep(50);
    }
    if (!imgOk) problems.push(`${name}: moving it did not change the image`);
    if (!textOk) problems.push(`${name}: moving it did not change the readout`);
  }
  return problems;
}"""

_JS_MATHJAX_READY = """() => !window.MathJax ||
    (window.MathJax.startup && window.MathJax.startup.promise !== undefined)"""


def check_page(browser, url: str) -> list[str]:
    """Load *url* in a fresh browser context and return a list of problems.

    An empty list means the page passed every check of the module docstring.
    """
    problems: list[str] = []
    context = browser.new_context()
    context.set_default_timeout(TIMEOUT_MS)

    def route(r):
        parts = urlsplit(r.request.url)
        if parts.scheme in ("http", "https", "ws", "wss") and parts.hostname not in LOCAL_HOSTS:
            problems.append(f"request to a non-local host (aborted): {r.request.url[:160]}")
            r.abort()
        else:
            r.continue_()

    context.route("**/*", route)
    page = context.new_page()
    page.on(
        "console",
        lambda m: problems.append(f"console {m.type}: {m.text[:200]}")
        if m.type == "error"
        else None,
    )
    page.on("pageerror", lambda e: problems.append(f"JavaScript exception: {str(e)[:200]}"))

    def on_failed(req):
        parts = urlsplit(req.url)
        if parts.hostname in LOCAL_HOSTS:  # non-local ones are reported by route()
            problems.append(f"request failed ({req.failure}): {req.url[:160]}")

    def on_response(resp):
        if resp.status >= 400:
            problems.append(f"HTTP {resp.status}: {resp.url[:160]}")

    page.on("requestfailed", on_failed)
    page.on("response", on_response)
    try:
        resp = page.goto(url, wait_until="load")
        if resp is None or resp.status != 200:
            problems.append(f"page answered {resp.status if resp else 'nothing'}, not 200")
            return problems
        page.wait_for_function(_JS_MATHJAX_READY)
        page.evaluate("() => window.MathJax ? MathJax.startup.promise.then(() => true) : true")
        page.wait_for_load_state("networkidle")
        bad_imgs = page.evaluate(_JS_IMAGES)
        problems += [f"image not loaded: {s}" for s in bad_imgs]
        problems += page.evaluate(_JS_MATH)
        problems += page.evaluate(_JS_ANIMATIONS)
        problems += page.evaluate(_JS_SLIDERS)
        page.wait_for_load_state("networkidle")  # late requests count too
    except Exception as exc:  # noqa: BLE001 - report, do not crash the run
        problems.append(f"checker error: {type(exc).__name__}: {str(exc)[:300]}")
    finally:
        context.close()
    return problems
