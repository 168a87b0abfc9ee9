#!/bin/bash
# The exact data and training commands that made lashgen/segment/models/lashseg.onnx, and the
# held-out sets and evaluation behind docs/segmenter.md. Needs only lashgen (pip install
# 'lashgen[train]'). Usage: tools/train_shipped_segmenter.sh [DATA_DIR] [data|train|curve|eval|photos|all]
# Samples depend only on (seed, index), so every folder below is rebuilt bit for bit.
set -euo pipefail
D=${1:-data/segmenter}
STAGE=${2:-all}
PY=${PYTHON:-python}
# --lash-spp 0 --eye-spp 0 (and 30 spp for the default-settings sets): the render settings the shipped model's
# data and evaluation were made with, before synth's defaults gained extra samples on the lash and eye pixels.
# --no-photo: the training data are renders as they are (train-segmenter --photo would pass every crop through
# the camera and photo pipeline anew instead, lashgen.photo, so that no crop sees the same degradation twice).
SYNTH="$PY -m lashgen synth --width 256 --height 192 --spp 8 --lash-spp 0 --eye-spp 0 --workers 1 --quiet --no-photo"
HERE=$(cd "$(dirname "$0")" && pwd)
# the shipped model's data and held-out sets were made before the people's cosmetics, stray hair, glasses and
# the photo steps existed: these options render them as they were, bit for bit
BEFORE="--no-photo --config $HERE/segmenter/before_people.json"
# the held-out sets (data stage), scored by the curve and eval stages
HELD="$D/heldout_studio320 $D/heldout_studio640 $D/heldout_studio640_default $D/heldout_studio640_new $D/heldout_studio640_now $D/heldout_studio640_all $D/heldout_light $D/heldout_light640_default $D/heldout_light640_now $D/heldout_capture12_1024 $D/heldout_capture12_2048"

if [[ $STAGE == data || $STAGE == all ]]; then
  # training data: 120 studio samples (default camera ranges, fov 11-15.5 deg) and 80 close-ups
  # (fov 2.5-6 deg: lashes several px wide, the scale of 2048x1536 rig views processed at 1024x768)
  $SYNTH --n 120 --out $D/wide --seed 1000 $BEFORE
  $SYNTH --n 80 --out $D/zoom --seed 1001 $BEFORE --config $HERE/segmenter/zoom.json
  # and 40 studio samples at 512x384: brows and lid margins at the scale of a 640x480 render,
  # where a model that saw them only at 256x192 took brow hairs for lashes
  $PY -m lashgen synth --width 512 --height 384 --spp 8 --lash-spp 0 --eye-spp 0 --workers 1 --quiet --n 40 \
      --out $D/wide512 --seed 1002 $BEFORE
  # held-out: other seeds, other resolutions, other lighting ranges, the capture12 rig's views.
  # Their truth mattes use 256 label rays a pixel (64 at the rig's sizes): at 320x240 the default
  # 16-ray matte itself scores only IoU 0.69 at alpha 0.5 against a 256-ray one, most lash
  # pixels there being partly covered, so a 16-ray truth would cap every model below 0.70.
  TRUTH="--config $HERE/segmenter/heldout_truth.json"
  $PY -m lashgen synth --n 12 --out $D/heldout_studio320 --width 320 --height 240 --spp 8 --lash-spp 0 --eye-spp 0 --seed 5000 --workers 1 --quiet $BEFORE $TRUTH
  $PY -m lashgen synth --n 12 --out $D/heldout_studio640 --width 640 --height 480 --spp 8 --lash-spp 0 --eye-spp 0 --seed 5000 --workers 1 --quiet $BEFORE $TRUTH
  # and 24 people (the first 12 are studio640's) at synth's former default render settings (30 spp)
  $PY -m lashgen synth --n 24 --out $D/heldout_studio640_default --spp 30 --lash-spp 0 --eye-spp 0 --seed 5000 --workers 1 \
      --quiet $BEFORE $TRUTH
  # the same 24 people at the render defaults of a later stop (25 spp + 16 on the lash pixels)
  $PY -m lashgen synth --n 24 --out $D/heldout_studio640_new --spp 25 --lash-spp 16 --eye-spp 0 --seed 5000 --quiet $BEFORE $TRUTH
  # and at the render defaults of the stop after (16 spp + 25 on the lash pixels + 25 on the eye's refraction)
  $PY -m lashgen synth --n 24 --out $D/heldout_studio640_now --spp 16 --lash-spp 25 --eye-spp 25 --seed 5000 --quiet $BEFORE $TRUTH
  $SYNTH --n 12 --out $D/heldout_light --seed 6000 $BEFORE --config $HERE/segmenter/heldout_lighting.json
  # 24 people (the first 12 are light's) under the held-out lighting at synth's former default
  # render settings (640x480, 30 spp): 24 like the studio sets (it held only the first 12 before;
  # a set of 12 people varies by several hundredths of IoU, docs/segmenter.md)
  $PY -m lashgen synth --n 24 --out $D/heldout_light640_default --spp 30 --lash-spp 0 --eye-spp 0 --seed 6000 --workers 1 --quiet \
      $BEFORE --config $HERE/segmenter/heldout_lighting.json
  $PY -m lashgen synth --n 24 --out $D/heldout_light640_now --spp 16 --lash-spp 25 --eye-spp 25 --seed 6000 --quiet \
      $BEFORE --config $HERE/segmenter/heldout_lighting.json
  # the same 24 people at synth's full defaults: the render defaults, the people's cosmetics, stray
  # hair, glasses and the photo steps
  $PY -m lashgen synth --n 24 --out $D/heldout_studio640_all --seed 5000 --quiet $TRUTH
  $PY $HERE/segmenter/render_capture12_views.py --out $D/heldout_capture12_1024 --views cam00 cam06 \
      --width 1024 --height 768 --spp 8 --label-samples 64 --seed 7
  $PY $HERE/segmenter/render_capture12_views.py --out $D/heldout_capture12_2048 --views cam00 cam06 \
      --width 2048 --height 1536 --spp 8 --label-samples 64 --seed 7
fi

if [[ $STAGE == train || $STAGE == all ]]; then
  # the shipped model: 221 training + 19 held-out samples, 8 random 96x96 crops a step, a U-Net of
  # widths 32-48-64-96-128 with three full-resolution blocks (0.87 M parameters), bfloat16
  # autocast (about 2x faster steps on a CPU with bf16 units; weights and export stay float32),
  # 5000 epochs or 75 minutes, whichever comes first (the one-cycle schedule follows whichever is
  # further along, so the run anneals either way; lashseg.json records what it ran: 75 min, 627
  # epochs, 17 529 steps on one core while the other trained a second model). --veil and
  # --lash-fade: washed-out images and pale lashes, for lighting the data never shows
  $PY -m lashgen train-segmenter --data $D/wide:120 --data $D/zoom:80 --data $D/wide512:40 \
      --out $D/models/lashseg.onnx --epochs 5000 --size 96 --batch 8 --lr 3e-3 --seed 0 --threads 1 \
      --widths 32,48,64,96,128 --stem-depth 3 --precision bf16 --max-minutes 75 --veil 0.3 --lash-fade 0.5
fi

if [[ $STAGE == photos ]]; then
  # the real-photo candidates of docs/segmenter.md ("Training for real photos"), each trained like the shipped
  # model: (1) its data with the camera and photo pipeline on every crop; (2) data of synth's people of that
  # stop (natural clumping, mascara, extensions, light lashes, stray scalp hair, glasses frames) with it
  $PY -m lashgen train-segmenter --data $D/wide:120 --data $D/zoom:80 --data $D/wide512:40 \
      --out $D/models/photo.onnx --epochs 5000 --size 96 --batch 8 --lr 3e-3 --seed 0 --threads 1 \
      --widths 32,48,64,96,128 --stem-depth 3 --precision bf16 --max-minutes 75 --veil 0.3 --lash-fade 0.5 --photo
  # (people_v2.json: the people as they were before make-up and fringes)
  V2="--config $HERE/segmenter/people_v2.json"
  $SYNTH --n 120 --out $D/v2_wide --seed 1000 $V2
  $SYNTH --n 80 --out $D/v2_zoom --seed 1001 --config $HERE/segmenter/zoom.json $V2
  $PY -m lashgen synth --width 512 --height 384 --spp 8 --lash-spp 0 --eye-spp 0 --workers 1 --quiet --no-photo --n 40 \
      --out $D/v2_wide512 --seed 1002 $V2
  $PY -m lashgen train-segmenter --data $D/v2_wide:120 --data $D/v2_zoom:80 --data $D/v2_wide512:40 \
      --out $D/models/people_photo.onnx --epochs 5000 --size 96 --batch 8 --lr 3e-3 --seed 0 --threads 1 \
      --widths 32,48,64,96,128 --stem-depth 3 --precision bf16 --max-minutes 75 --veil 0.3 --lash-fade 0.5 --photo
  # (3) the people's data with half the crops through the photo pipeline, 110 minutes; (4) data of synth's
  # people with make-up and fringes too, half the crops through the photo pipeline, 68 minutes (both side by side)
  $PY -m lashgen train-segmenter --data $D/v2_wide:120 --data $D/v2_zoom:80 --data $D/v2_wide512:40 \
      --out $D/models/people_photo50.onnx --epochs 5000 --size 96 --batch 8 --lr 3e-3 --seed 0 --threads 1 \
      --widths 32,48,64,96,128 --stem-depth 3 --precision bf16 --max-minutes 110 --veil 0.3 --lash-fade 0.5 --photo 0.5
  $SYNTH --n 120 --out $D/v3_wide --seed 1000
  $SYNTH --n 80 --out $D/v3_zoom --seed 1001 --config $HERE/segmenter/zoom.json
  $PY -m lashgen synth --width 512 --height 384 --spp 8 --lash-spp 0 --eye-spp 0 --workers 1 --quiet --no-photo --n 40 \
      --out $D/v3_wide512 --seed 1002
  $PY -m lashgen train-segmenter --data $D/v3_wide:120 --data $D/v3_zoom:80 --data $D/v3_wide512:40 \
      --out $D/models/v3_photo50.onnx --epochs 5000 --size 96 --batch 8 --lr 3e-3 --seed 0 --threads 1 \
      --widths 32,48,64,96,128 --stem-depth 3 --precision bf16 --max-minutes 68 --veil 0.3 --lash-fade 0.5 --photo 0.5
  for m in photo people_photo people_photo50 v3_photo50; do
    $PY -m lashgen eval-segmenter $D/models/$m.onnx $D/heldout_studio640_now $D/heldout_studio640_all \
        --json $D/eval_$m.json
  done
  $PY $HERE/segmenter/gallery.py --model lashgen/segment/models/lashseg.onnx --model $D/models/photo.onnx \
      --model $D/models/people_photo.onnx --only light_eyes.jpg mascara_redhead.jpg redeye_closeup.png \
      --out docs/figures/segmenter_gallery_ablation.png --json docs/results/segmenter_gallery_ablation.json
fi

if [[ $STAGE == curve ]]; then
  # training-set size curve: the default network for the same ~4000 optimiser steps (batch 8)
  # on 50 to 1000 samples at 256x192 and 8 spp, 3/5 studio and 2/5 close-ups. Its folders'
  # first 120 and 80 samples are the training set's (samples depend only on (seed, index)).
  # Scored on the held-out sets of the data stage.
  $PY -m lashgen synth --width 256 --height 192 --spp 8 --lash-spp 0 --eye-spp 0 --quiet --n 600 --out $D/curve_wide --seed 1000
  $PY -m lashgen synth --width 256 --height 192 --spp 8 --lash-spp 0 --eye-spp 0 --quiet --n 400 --out $D/curve_zoom --seed 1001 \
      --config $HERE/segmenter/zoom.json
  curve() {  # name, samples, epochs: studio = 3/5 of the samples, close-ups = 2/5
    $PY -m lashgen train-segmenter --data $D/curve_wide:$(($2 * 3 / 5)) --data $D/curve_zoom:$(($2 * 2 / 5)) \
        --out $D/models/$1$2.onnx --epochs $3 --size 96 --batch 8 --lr 3e-3 --seed 0 --threads 1 --quiet
  }
  curve curve 50 667 & curve curve 100 334 & wait
  curve curve 200 174 & curve curve 400 87 & wait
  curve curve 1000 35
  # and 4x the steps (~16 000) on 200 and on 1000 samples
  curve long 200 696 & curve long 1000 139 & wait
  for m in curve50 curve100 curve200 curve400 curve1000 long200 long1000; do
    $PY -m lashgen eval-segmenter $D/models/$m.onnx $HELD --json $D/eval_$m.json
  done
fi

if [[ $STAGE == eval || $STAGE == all ]]; then
  $PY -m lashgen eval-segmenter $D/models/lashseg.onnx $HELD --json $D/eval_lashseg.json
  $PY $HERE/segmenter/gabor_baseline.py --calibrate $D/wide $D/zoom --calibrate-limit 12 --data $HELD \
      --json $D/eval_gabor.json
fi
