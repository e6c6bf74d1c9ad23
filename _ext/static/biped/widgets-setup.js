/* Loaded before require.js and the ipywidgets embed bundle (see
 * nb_ipywidgets_js in _config.yml) on pages with widget output.
 *
 * 1. The embed bundle derives the URL of its fonts from the require.js URL
 *    of its own AMD modules ("@jupyter-widgets/..."), which by default is
 *    relative to the *page*, where there are no fonts. A require.js
 *    configuration given before require.js loads maps those module ids to the
 *    vendored bundle's folder (_static/widgets/), where the fonts are.
 * 2. @jupyter-widgets/html-manager 1.x typesets widget labels with the
 *    MathJax 2 API (MathJax.Hub.Queue); the book runs MathJax 3. A minimal
 *    Hub.Queue that forwards to MathJax 3's typesetPromise avoids the
 *    "Cannot read properties of undefined (reading 'Queue')" exception.
 */
(function () {
  var here = document.currentScript && document.currentScript.src;
  if (here) {
    var widgets = new URL("../widgets/", here).href;
    window.__jupyter_widgets_assets_path__ = widgets;
    var dir = widgets.replace(/\/$/, "");
    window.require = {
      paths: {
        "@jupyter-widgets/html-manager/dist": dir,
        "@jupyter-widgets": dir
      }
    };
  }
  function installHub() {
    var mj = window.MathJax;
    if (!mj || mj.Hub) return;
    mj.Hub = {
      Queue: function (job) {
        var el = job && job[2];
        var m = window.MathJax;
        var ready = m && m.startup && m.startup.promise ? m.startup.promise : Promise.resolve();
        ready.then(function () {
          if (m && m.typesetPromise) return m.typesetPromise(el ? [el] : undefined);
        });
      }
    };
  }
  installHub();
  document.addEventListener("DOMContentLoaded", installHub);
  window.addEventListener("load", installHub);
})();
