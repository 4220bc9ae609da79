#!/usr/bin/env bash
# Trains firmware-sim/models/bluerov2_heavy_ss.rvnt, the state-space model
# rovnet-sim --mavlink and the STM32F405 image fly by default: the demo's
# state-space recipe (its four logs: operator 900 s, multisine 600 s and
# PRBS 300 s to train, operator 300 s to validate, with its seeds and
# Gauss-Markov currents; --attitude euler, fast tanh, 6 s -> 30 s -> whole
# windows, 800 iterations) on the bluerov2-heavy preset.
#
# The controller's models take tau_x, tau_z, tau_n (a pilot's surge, heave
# and yaw; ArduSub holds roll and pitch), so each log is simulated twice:
# once to generate the excitation, which moves all six of the Heavy's
# axes, and once replaying only its tau_x, tau_z and tau_n columns (the
# others are then zero), so that the model is trained on the motion those
# three inputs cause.
#
#   bash scripts/train_bluerov2_heavy.sh [OUT_DIR]   (default: a temporary directory)
set -euo pipefail
cd "$(dirname "$0")/.."
dir="${1:-$(mktemp -d)}"
mkdir -p "$dir"
rovnet() { cargo run -q --release -p host-tools --bin rovnet -- "$@"; }
# name excitation seconds seed mean-current(m/s)
while read -r name kind seconds seed speed; do
  gm="$speed,$((seed * 47 % 360)),0.03,15,120"
  rovnet simulate --vehicle bluerov2-heavy --excitation "$kind" --duration "$seconds" \
    --seed "$seed" --current-gm "$gm" --out "$dir/$name.full.csv"
  cut -d, -f1,2,4,7 "$dir/$name.full.csv" > "$dir/$name.thrust.csv"
  rovnet simulate --vehicle bluerov2-heavy --inputs "$dir/$name.thrust.csv" \
    --seed "$seed" --current-gm "$gm" --out "$dir/$name.csv"
done <<'LOGS'
train_operator operator 900 11 0.1
train_multisine multisine 600 12 0.25
train_prbs prbs 300 13 0.0
val_operator operator 300 21 0.15
LOGS
rovnet train --model statespace --attitude euler --activation fast-tanh --windows 6,30,0 \
  --iters 800 --inputs tau_x,tau_z,tau_n --outputs u,v,w,p,q,r \
  --data "$dir/train_operator.csv" --data "$dir/train_multisine.csv" --data "$dir/train_prbs.csv" \
  --val "$dir/val_operator.csv" --out firmware-sim/models/bluerov2_heavy_ss.rvnt
