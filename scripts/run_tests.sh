#!/usr/bin/env bash
# Test stages for `make test` (all of them, in order) or `make unit|nbval|browser`.
#
#   unit     pytest -n 2: tests/ and the doctests of biped/ (not the browser tests)
#   nbval    pytest --nbval over book/*.ipynb: stored outputs must be reproduced
#   book     strict Jupyter Book build (scripts/build_book.sh)
#   browser  Playwright + Debian chromium over every page of _toc.yml, and the
#            checker's own tests on generated fixture pages
#
# Every stage runs even when an earlier one failed (the browser stage is skipped
# if the book did not build), then a timing summary is printed. The exit status
# is non-zero if any stage failed. pytest's exit code 5 ("no tests collected")
# counts as a pass with status "no tests" for the unit and nbval stages, since
# the package and the notebooks are written in parallel; the browser stage
# always has tests, so 5 there is a failure.
set -uo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTEST=("$VENV/bin/python" -m pytest -p no:cacheprovider)

[[ $# -gt 0 ]] || set -- unit nbval book browser

# The browser tests must not skip for a missing book inside `make test`.
export BIPED_REQUIRE_BOOK=1

names=() secs=() states=()
failed=0

run_stage() {  # run_stage NAME  CMD...
    local name=$1; shift
    printf '\n========== stage: %s ==========\n' "$name"
    local t0 t1 rc=0 state
    t0=$(date +%s.%N)
    "$@" || rc=$?
    t1=$(date +%s.%N)
    case $rc in
        0) state=passed ;;
        5) if [[ $name == unit || $name == nbval ]]; then state="no tests"; rc=0
           else state="FAILED (no tests collected)"; fi ;;
        *) state="FAILED (exit $rc)" ;;
    esac
    [[ $rc -ne 0 ]] && failed=1
    names+=("$name"); states+=("$state")
    secs+=("$(awk -v a="$t0" -v b="$t1" 'BEGIN{printf "%.1f", b-a}')")
    return $rc
}

skip_stage() {  # skip_stage NAME REASON
    names+=("$1"); secs+=("0.0"); states+=("skipped: $2")
    printf '\n========== stage: %s (skipped: %s) ==========\n' "$1" "$2"
}

stage_unit() {
    "${PYTEST[@]}" -n 2 --dist loadfile --durations=5 -m "not browser" tests biped
}

stage_nbval() {
    shopt -s nullglob
    local nbs=(book/*.ipynb)
    if [[ ${#nbs[@]} -eq 0 ]]; then
        echo "no notebooks in book/"
        return 5
    fi
    # -n 2 --dist loadfile: one notebook (one kernel) per worker.
    "${PYTEST[@]}" -n 2 --dist loadfile --durations=5 --nbval --nbval-sanitize-with tests/nbval_sanitize.cfg \
        --nbval-cell-timeout 600 --ignore=_build -o addopts="" "${nbs[@]}"
}

stage_browser() {
    "${PYTEST[@]}" -m browser -o addopts="" tests/test_book_browser.py tests/test_browser_check.py
}

book_ok=1
for stage in "$@"; do
    case "$stage" in
        unit) run_stage unit stage_unit ;;
        nbval) run_stage nbval stage_nbval ;;
        book) run_stage book scripts/build_book.sh || book_ok=0 ;;
        browser)
            if [[ $book_ok -eq 1 ]]; then
                run_stage browser stage_browser
            else
                skip_stage browser "book build failed"; failed=1
            fi ;;
        *) echo "unknown stage: $stage" >&2; exit 2 ;;
    esac
done

printf '\n========== summary ==========\n'
printf '%-10s %9s  %s\n' stage seconds status
total=0
for i in "${!names[@]}"; do
    printf '%-10s %9s  %s\n' "${names[$i]}" "${secs[$i]}" "${states[$i]}"
    total=$(awk -v a="$total" -v b="${secs[$i]}" 'BEGIN{printf "%.1f", a+b}')
done
printf '%-10s %9s\n' total "$total"
if [[ -f _build/book-build.log ]] && [[ " $* " == *" book "* ]]; then
    printf '\nnotebook execution in the book build:\n'
    sed -n 's/^.*\/\(book\/[^ ]*\): Executed notebook in \([0-9.]*\) seconds.*$/  \1  \2 s/p' \
        _build/book-build.log
fi
if [[ $failed -ne 0 ]]; then
    echo "RESULT: FAILED"
    exit 1
fi
echo "RESULT: all stages passed"
