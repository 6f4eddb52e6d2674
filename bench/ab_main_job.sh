#!/usr/bin/env bash
# The default drop_trial run, an earlier revision against the working tree, side by side: the two
# alternate (A B A B ...) so both see the same machine; wall time, CPU time, exit code and the five peaks of each.
#   bench/ab_main_job.sh REVISION [RUNS] [drop_trial options...]     (default 3 runs, --loop stack)
# REVISION is checked out into a git worktree with its own venv (scripts/setup --no-run, ~80 s the
# first time; kept under $AB_CACHE, default /tmp/leg_ab) so its nodes, config and drop_trial are its own.
# Writes bench/results/ab_main_job.md.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
revision="${1:?usage: bench/ab_main_job.sh REVISION [RUNS] [drop_trial options...]}"
runs="${2:-3}"
shift $(( $# >= 2 ? 2 : 1 ))
options=("$@")
(( ${#options[@]} )) || options=(--loop stack)
cache="${AB_CACHE:-/tmp/leg_ab}"
commit="$(git -C "$root" rev-parse --short "$revision")"
tree="$cache/$commit"
mkdir -p "$cache"
if [[ ! -d "$tree" ]]; then
  git -C "$root" worktree add --detach -f "$tree" "$commit" >/dev/null
fi
if [[ ! -x "$tree/.venv/bin/drop_trial" ]]; then
  (cd "$tree" && VENV="$tree/.venv" scripts/setup --no-run >/dev/null)
fi
out="$(mktemp -d /tmp/ab_main_job.XXXXXX)"
trap 'rm -rf "$out"' EXIT

one() {   # one() SIDE RUN: one default run of that side; prints a table row
  local side=$1 run=$2 project venv
  if [[ $side == A ]]; then project=$tree; else project=$root; fi
  venv="$project/.venv"
  (
    export VENV="$venv"
    # shellcheck source=/dev/null
    source "$project/scripts/env.sh"
    export ROS_DOMAIN_ID=60
    started=$(date +%s.%N)
    set +e
    /usr/bin/time -f '%U %S' -o "$out/$side$run.cpu" \
      drop_trial "${options[@]}" --output "$out/$side$run" > "$out/$side$run.log" 2>&1
    code=$?
    set -e
    wall=$(echo "$(date +%s.%N) - $started" | bc)
    peaks=$(grep -E '^ *(none|velocity_planning|vmc|sigmoid|min_peak_force) +[0-9]+ ' "$out/$side$run.log" \
            | awk '{printf "%s %s; ", $1, $3}')
    cpu=$(awk '{print $1 + $2}' "$out/$side$run.cpu")     # user + system of drop_trial and its nodes
    printf '| %s | %s | %.1f | %.1f | %s | %s | %s |\n' "$side" "$run" "$wall" "$cpu" "$code" "$peaks" \
           "$(cut -d' ' -f1-3 /proc/loadavg)"
  )
}

rows=()
load_before="$(uptime)"
for run in $(seq 1 "$runs"); do
  for side in A B; do
    rows+=("$(one "$side" "$run")")
    echo "${rows[-1]}"
  done
done
load_after="$(uptime)"
median() { sort -n | awk '{v[NR]=$1} END {print (NR % 2) ? v[(NR+1)/2] : (v[NR/2] + v[NR/2+1]) / 2}'; }
a=$(printf '%s\n' "${rows[@]}" | awk -F'|' '$2 ~ /A/ {print $4}' | median)
b=$(printf '%s\n' "${rows[@]}" | awk -F'|' '$2 ~ /B/ {print $4}' | median)
cpu_a=$(printf '%s\n' "${rows[@]}" | awk -F'|' '$2 ~ /A/ {print $5}' | median)
cpu_b=$(printf '%s\n' "${rows[@]}" | awk -F'|' '$2 ~ /B/ {print $5}' | median)
result="$root/bench/results/ab_main_job.md"
{
  echo "# The default drop_trial run: $commit (A) against the working tree (B), side by side"
  echo
  echo "$(date -u +%Y-%m-%dT%H:%M:%S+00:00), working tree at $(git -C "$root" rev-parse --short HEAD)$(git -C "$root" diff --quiet || echo ' + uncommitted changes'), $(uname -m), $(nproc) cores"
  echo
  echo "Command: \`bench/ab_main_job.sh $revision $runs ${options[*]}\` (A and B alternate)"
  echo
  echo "| side | run | wall [s] | CPU [s] | exit | peaks [N] | load (1/5/15 min) after |"
  echo "|---|---|---|---|---|---|---|"
  printf '%s\n' "${rows[@]}"
  echo
  echo "Median wall: A $a s, B $b s, B / A $(printf '%.3f' "$(echo "scale=4; $b / $a" | bc)")."
  echo "Median CPU (user + system, drop_trial and its nodes): A $cpu_a s, B $cpu_b s, B / A $(printf '%.3f' "$(echo "scale=4; $cpu_b / $cpu_a" | bc)")."
  echo "Machine load before: \`$load_before\`; after: \`$load_after\`."
} > "$result"
cat "$result"
