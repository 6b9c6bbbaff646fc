#!/bin/sh
# Runs every fuzz target in turn for SECONDS each (default 600), one job,
# niced, with libFuzzer's memory and time limits; logs in
# tools/fuzz/logs/<target>.log, crashes in tools/fuzz/artifacts/<target>/.
# Run from the repository root after tools/fuzz/seed.sh. Targets can be
# named after SECONDS (default: all five). The targets are built once
# (`cargo fuzz build`) and then run directly, so editing the crate during a
# run does not rebuild it between targets.
set -u
seconds=${1:-600}
[ $# -gt 0 ] && shift
targets=${*:-read_gltf read_glb read_obj read_stl decode}
mkdir -p tools/fuzz/logs
nice -n 10 cargo +nightly fuzz build -s none -a --fuzz-dir tools/fuzz || exit 2
bin=tools/fuzz/target/x86_64-unknown-linux-gnu/release
for t in $targets; do
    echo "== $t ($seconds s)"
    mkdir -p "tools/fuzz/artifacts/$t"
    nice -n 10 "$bin/$t" "tools/fuzz/corpus/$t" -artifact_prefix="tools/fuzz/artifacts/$t/" \
        -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 -max_len=65536 -print_final_stats=1 \
        > "tools/fuzz/logs/$t.log" 2>&1
    echo "$t: exit $?"
    grep -E '^(stat::|Done|==.*ERROR|SUMMARY)|#[0-9]+.*DONE' "tools/fuzz/logs/$t.log" | tail -12
done
