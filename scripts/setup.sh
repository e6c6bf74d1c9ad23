#!/usr/bin/env bash
# Idempotent setup for the book and the tests. Called by `make setup`.
#
#   scripts/setup.sh venv      .venv with python3.11; (re)install environment.txt
#                              only when it or pyproject.toml changed
#   scripts/setup.sh vendor    offline web assets in _vendor/ (npm pack, pinned)
#   scripts/setup.sh chromium  Debian chromium for the browser tests
#
# Each step is a no-op (well under a second) when already done.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON=${PYTHON:-python3.11}
VENV=${VENV:-.venv}
VENDOR=_vendor

# Pinned front-end packages (npm registry). Changing a pin re-vendors.
MATHJAX=mathjax@3.2.2
HTML_MANAGER=@jupyter-widgets/html-manager@1.0.15   # ipywidgets 8 embed bundle
REQUIREJS=requirejs@2.3.8
FONTAWESOME=font-awesome@4.7.0   # icons of matplotlib's to_jshtml animations

log() { printf '[setup] %s\n' "$*"; }

env_hash() {
    cat environment.txt pyproject.toml | sha256sum | cut -d' ' -f1
}

setup_venv() {
    if [[ ! -x "$VENV/bin/python" ]]; then
        command -v "$PYTHON" >/dev/null || { echo "error: $PYTHON not found" >&2; exit 1; }
        log "creating $VENV with $PYTHON"
        "$PYTHON" -m venv "$VENV"
    fi
    local stamp="$VENV/.biped-env-stamp" want have=""
    want=$(env_hash)
    [[ -f "$stamp" ]] && have=$(cat "$stamp")
    if [[ "$want" != "$have" ]]; then
        log "installing environment.txt into $VENV (pins or pyproject.toml changed)"
        "$VENV/bin/python" -m pip install --disable-pip-version-check -q -r environment.txt
        echo "$want" > "$stamp"
    fi
}

setup_vendor() {
    local want="$MATHJAX $HTML_MANAGER $REQUIREJS $FONTAWESOME" have=""
    [[ -f "$VENDOR/.stamp" ]] && have=$(cat "$VENDOR/.stamp")
    if [[ "$want" == "$have" && -f "$VENDOR/mathjax/tex-chtml.js" \
          && -f "$VENDOR/widgets/embed-amd.js" && -f "$VENDOR/require/require.js" \
          && -f "$VENDOR/font-awesome/css/font-awesome.min.css" ]]; then
        return 0
    fi
    command -v npm >/dev/null || { echo "error: npm not found (apt-get install -y npm)" >&2; exit 1; }
    log "vendoring $want into $VENDOR/"
    local tmp
    tmp=$(mktemp -d)
    trap 'rm -rf "$tmp"' RETURN
    (cd "$tmp" && npm pack --silent "$MATHJAX" "$HTML_MANAGER" "$REQUIREJS" "$FONTAWESOME" >/dev/null)
    local t
    for t in "$tmp"/*.tgz; do
        mkdir -p "${t%.tgz}" && tar -xzf "$t" -C "${t%.tgz}"
    done
    rm -rf "$VENDOR.new" && mkdir -p "$VENDOR.new"/{widgets,require}
    # MathJax: the whole es5 tree (combined components, fonts, autoloaded extensions).
    cp -r "$tmp"/mathjax-*/package/es5 "$VENDOR.new/mathjax"
    cp "$tmp"/mathjax-*/package/LICENSE "$VENDOR.new/mathjax/"
    # Widget manager: embed-amd.js plus the fonts its CSS refers to (same folder).
    cp "$tmp"/jupyter-widgets-html-manager-*/package/dist/embed-amd.js \
       "$tmp"/jupyter-widgets-html-manager-*/package/dist/*.{woff,woff2,ttf,eot,svg} \
       "$VENDOR.new/widgets/"
    cp "$tmp"/requirejs-*/package/require.js "$VENDOR.new/require/"
    # Font Awesome 4: css/ and fonts/ (the css refers to ../fonts/).
    mkdir -p "$VENDOR.new/font-awesome"
    cp -r "$tmp"/font-awesome-*/package/{css,fonts} "$VENDOR.new/font-awesome/"
    rm -f "$VENDOR.new/font-awesome/css/"*.map
    echo "$want" > "$VENDOR.new/.stamp"
    rm -rf "$VENDOR" && mv "$VENDOR.new" "$VENDOR"
}

setup_chromium() {
    if [[ -x /usr/bin/chromium ]]; then
        return 0
    fi
    command -v apt-get >/dev/null || { echo "error: /usr/bin/chromium missing and no apt-get" >&2; exit 1; }
    log "installing Debian chromium (apt-get)"
    local sudo=""
    [[ $(id -u) -ne 0 ]] && sudo=sudo
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq chromium >/dev/null
}

[[ $# -gt 0 ]] || set -- venv vendor
for step in "$@"; do
    case "$step" in
        venv) setup_venv ;;
        vendor) setup_vendor ;;
        chromium) setup_chromium ;;
        *) echo "unknown setup step: $step" >&2; exit 2 ;;
    esac
done
