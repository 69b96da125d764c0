#!/usr/bin/env bash
# Montezuma room 1 from pixels (84x84x4 frames, NatureCNN) on one GPU: the prepared run of
# issue 9's item 9. The device machine starts bare, so install first; results go to $OUT
# (or benchmarks/results/montezuma_pixels when run by hand).
#
#   bash benchmarks/montezuma_pixels_gpu.sh            # STEPS=200000 by default
#
# The budget fits one 10-minute device call: the pixel env, not the GPU, sets the pace.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT_DIR="${OUT:-benchmarks/results}/montezuma_pixels"
STEPS="${STEPS:-200000}"
python -m pip install --quiet torch==2.13.0 2>/dev/null || true   # keeps a CUDA build if there
python -m pip install --quiet ".[atari]"
python -c "import torch; print('cuda:', torch.cuda.is_available())"
timeout "${LIMIT_S:-540}" python benchmarks/montezuma.py --obs pixels --device cuda \
  --methods prl-eps --protocols curriculum --timeout-terminates \
  --steps "$STEPS" --buffer-size 100000 --eval-freq 50000 --eval-games 5 \
  --final-eval-games 20 --out-dir "$OUT_DIR" || echo "stopped at the time limit: partial CSVs in $OUT_DIR"
python benchmarks/montezuma.py --summarize --out-dir "$OUT_DIR" || true
