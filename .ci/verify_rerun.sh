#!/usr/bin/env bash
# Records a short run to a Rerun file and checks it with the `rerun` CLI of the matching SDK.
#   .ci/verify_rerun.sh            (builds fivefold first unless FIVEFOLD is set)
# Environment: FIVEFOLD=path/to/fivefold, RRD=output file (default: a temporary file).
set -euo pipefail
cd "$(dirname "$0")/.."

RERUN_VERSION=0.36.3
if ! command -v rerun >/dev/null 2>&1 || ! rerun --version 2>/dev/null | grep -q " ${RERUN_VERSION} "; then
    python3 -m pip install --quiet "rerun-sdk==${RERUN_VERSION}"
fi
rerun --version
# The CLI asks about usage statistics on first start; CI has no use for them.
rerun analytics disable >/dev/null 2>&1 || true

if [[ -z "${FIVEFOLD:-}" ]]; then
    cargo build --release --quiet
    FIVEFOLD="${CARGO_TARGET_DIR:-target}/release/fivefold"
fi

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
rrd="${RRD:-$work/smoke.rrd}"

"$FIVEFOLD" run configs/smoke.toml --steps 300 --out "$work/out" --quiet \
    --rerun "$rrd" --rerun-every 100
test -s "$rrd" || { echo "no recording at $rrd" >&2; exit 1; }
test ! -e "$rrd.tmp" || { echo "$rrd.tmp left behind" >&2; exit 1; }

rerun rrd verify "$rrd"

# The entities the recorder promises.
listing="$(rerun rrd print "$rrd" 2>/dev/null)"
for entity in /grains /walls /network/strong /network/weak /box \
    /series/p_wall /series/mu_eff /series/kinetic_energy /series/coordination; do
    grep -q " - ${entity} - " <<<"$listing" || { echo "missing entity $entity" >&2; exit 1; }
done
echo "verify_rerun: OK ($rrd)"
