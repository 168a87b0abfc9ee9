#!/bin/bash
# The exact data and training commands that made lashgen/segment/models/lashseg.onnx, and the
# held-out sets and evaluation behind docs/segmenter.md. Needs only lashgen (pip install
# 'lashgen[train]'). Usage: tools/train_shipped_segmenter.sh [DATA_DIR] [data|train|curve|eval|all]
# Samples depend only on (seed, index), so every folder below is rebuilt bit for bit.
set -euo pipefail
D=${1:-data/segmenter}
STAGE=${2:-all}
PY=${PYTHON:-python}
SYNTH="$PY -m lashgen synth --width 256 --height 192 --spp 8 --workers 1 --quiet"
HERE=$(cd "$(dirname "$0")" && pwd)

if [[ $STAGE == data || $STAGE == all ]]; then
  # training data: 50 studio samples (default camera ranges, fov 11-15.5 deg) and 40 close-ups
  # (fov 2.5-6 deg: lashes several px wide, the scale of 2048x1536 rig views processed at 1024x768)
  $SYNTH --n 50 --out $D/wide --seed 1000
  $SYNTH --n 40 --out $D/zoom --seed 1001 --config $HERE/segmenter/zoom.json
  # held-out: other seeds, another resolution, other lighting ranges, the capture12 rig's views
  $PY -m lashgen synth --n 12 --out $D/heldout_studio320 --width 320 --height 240 --spp 8 --seed 5000 --workers 1 --quiet
  $SYNTH --n 12 --out $D/heldout_light --seed 6000 --config $HERE/segmenter/heldout_lighting.json
  $PY $HERE/segmenter/render_capture12_views.py --out $D/heldout_capture12_1024 --views cam00 cam06 \
      --width 1024 --height 768 --spp 8 --label-samples 8 --seed 7
  $PY $HERE/segmenter/render_capture12_views.py --out $D/heldout_capture12_2048 --views cam00 cam06 \
      --width 2048 --height 1536 --spp 8 --label-samples 8 --seed 7
fi

if [[ $STAGE == train || $STAGE == all ]]; then
  # the shipped model: 83 training + 7 held-out samples, 8 random 96x96 crops a step, a 24-minute
  # budget (the one-cycle schedule follows elapsed time; here it ran 177 epochs, 1944 steps)
  $PY -m lashgen train-segmenter --data $D/wide:50 --data $D/zoom:40 --out $D/models/lashseg.onnx \
      --epochs 200 --size 96 --batch 8 --lr 3e-3 --seed 0 --threads 1 --max-minutes 24
fi

if [[ $STAGE == curve ]]; then
  # training-set size curve: the same 560 optimiser steps on 14, 28, 56 and 90 samples
  $PY -m lashgen train-segmenter --data $D/wide:8 --data $D/zoom:6 --out $D/models/curve14.onnx \
      --epochs 280 --size 96 --batch 8 --lr 3e-3 --seed 0 --threads 1 --quiet &
  $PY -m lashgen train-segmenter --data $D/wide:16 --data $D/zoom:12 --out $D/models/curve28.onnx \
      --epochs 140 --size 96 --batch 8 --lr 3e-3 --seed 0 --threads 1 --quiet &
  $PY -m lashgen train-segmenter --data $D/wide:32 --data $D/zoom:24 --out $D/models/curve56.onnx \
      --epochs 80 --size 96 --batch 8 --lr 3e-3 --seed 0 --threads 1 --quiet &
  $PY -m lashgen train-segmenter --data $D/wide:50 --data $D/zoom:40 --out $D/models/curve90.onnx \
      --epochs 51 --size 96 --batch 8 --lr 3e-3 --seed 0 --threads 1 --quiet &
  wait
fi

if [[ $STAGE == eval || $STAGE == all ]]; then
  HELD="$D/heldout_studio320 $D/heldout_light $D/heldout_capture12_1024 $D/heldout_capture12_2048"
  $PY -m lashgen eval-segmenter $D/models/lashseg.onnx $HELD --json $D/eval_lashseg.json
  $PY $HERE/segmenter/gabor_baseline.py --calibrate $D/wide $D/zoom --calibrate-limit 12 --data $HELD \
      --json $D/eval_gabor.json
fi
