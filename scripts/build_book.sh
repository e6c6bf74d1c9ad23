#!/usr/bin/env bash
# Strict Jupyter Book build into _build/html (-W -n --keep-going, every
# notebook executed: execute_notebooks: force, raise_on_error: true).
#
# On failure, print what to look at, after the full build output:
#   * the execution reports of failed notebooks (_build/html/reports/*.log,
#     written when a notebook error is turned into a warning);
#   * the notebook traceback (CellExecutionError) when raise_on_error stopped
#     the build;
#   * every WARNING/ERROR line of the build.
# The full output is kept in _build/book-build.log.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
LOG=_build/book-build.log

mkdir -p _build
rm -rf _build/html/reports
status=0
# --all: a fresh environment, so warnings of unchanged pages are raised again.
"$VENV/bin/jupyter-book" build . --builder html --path-output . --all \
    -W -n --keep-going 2>&1 | tee "$LOG" || status=$?

if [[ $status -eq 0 ]] && grep -q "build finished with problems\|There was an error in building" "$LOG"; then
    status=1
fi

if [[ $status -ne 0 ]]; then
    shopt -s nullglob
    logs=(_build/html/reports/*.log _build/html/reports/*/*.log)
    for f in "${logs[@]}"; do
        printf '\n===== execution report: %s =====\n' "$f"
        cat "$f"
    done
    if grep -q "CellExecutionError" "$LOG"; then
        printf '\n===== notebook error (raise_on_error) =====\n'
        sed -n '/CellExecutionError: An error occurred/,/The above exception was the direct cause/p' "$LOG" \
            | sed '$d'
        printf 'in: %s\n' "$(grep -o '^[^ ]*\.ipynb: Executing notebook' "$LOG" | tail -1 | sed 's/: Executing notebook//')"
    fi
    printf '\n===== warnings and errors =====\n'
    grep -E "(WARNING|ERROR|CRITICAL):" "$LOG" | grep -v "IPKernelApp\] WARNING" || echo "(none; see $LOG)"
    printf '\nbook build FAILED (exit %d); full output in %s\n' "$status" "$LOG" >&2
    exit "$status"
fi
echo "book built: _build/html/index.html"
