#!/usr/bin/env bash
# Strict Jupyter Book build into _build/html. On failure, print the execution
# reports (tracebacks) that Jupyter Book writes to _build/html/reports/.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}

rm -rf _build/html/reports
status=0
# --all: a fresh environment, so warnings of unchanged pages are raised again.
"$VENV/bin/jupyter-book" build . --builder html --path-output . --all \
    -W -n --keep-going || status=$?

if [[ $status -ne 0 ]]; then
    shopt -s nullglob
    logs=(_build/html/reports/*.log _build/html/reports/*/*.log)
    if [[ ${#logs[@]} -gt 0 ]]; then
        for f in "${logs[@]}"; do
            printf '\n===== execution report: %s =====\n' "$f"
            cat "$f"
        done
    fi
    printf '\nbook build FAILED (exit %d); see the warnings and reports above.\n' "$status" >&2
    exit "$status"
fi
echo "book built: _build/html/index.html"
