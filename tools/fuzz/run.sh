#!/bin/sh
# Runs every fuzz target in turn for SECONDS each (default 600), one job,
# niced, with libFuzzer's memory and time limits; logs in
# tools/fuzz/logs/<target>.log, crashes in tools/fuzz/artifacts/<target>/.
# Run from the repository root after tools/fuzz/seed.sh. Targets can be
# named after SECONDS (default: all five).
set -u
seconds=${1:-600}
[ $# -gt 0 ] && shift
targets=${*:-read_gltf read_glb read_obj read_stl decode}
mkdir -p tools/fuzz/logs
for t in $targets; do
    echo "== $t ($seconds s)"
    nice -n 10 cargo +nightly fuzz run -s none -a --fuzz-dir tools/fuzz "$t" "tools/fuzz/corpus/$t" -- \
        -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 -max_len=65536 -print_final_stats=1 \
        > "tools/fuzz/logs/$t.log" 2>&1
    echo "$t: exit $?"
    grep -E '^(stat::|Done|==.*ERROR|SUMMARY)|#[0-9]+.*DONE' "tools/fuzz/logs/$t.log" | tail -12
done
