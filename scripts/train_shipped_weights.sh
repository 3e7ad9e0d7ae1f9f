#!/usr/bin/env bash
# Reproduce the shipped reconstruction weights models/reconstruction/actor_net.pt, their
# benchmark and their model card, on a CPU (one process, one torch thread, on a 2-core
# machine shared with other jobs; see MODEL_CARD.md for the hours each phase took).
#
#   scripts/train_shipped_weights.sh            # train from scratch into runs/
#
# Six phases:
#   1. steps 0-10000 (runs/actor_net): the parametric generator only, 200 instances per
#      category; inputs normalised by their own box, tactile-like inputs from 4 mm up;
#      learning rate 1e-3, dropped to 1e-4 at step 8000 (with a constant 1e-3 the loss rose
#      again after step 3500); BN decay 0.5 -> 0.99 over 8000 steps.
#   2. steps 10000-16000, resumed: the floor normalisation (the box reaches down to the
#      table) and tactile-like inputs starting 4 to 45 mm up, as the simulated UR5 reaches;
#      learning rate 1e-4. Exported as runs/actor_net/phase2.pt (the weights shipped before
#      the generator families existed).
#   3. a fresh run (runs/actor_net_families) started from phase 2's weights: the mixed
#      generator families (600 instances per category, one family per category held out
#      and validated on), non-uniform scale and tilt augmentation, and the even-coverage
#      term (sliced 1-Wasserstein) added to the Chamfer loss: weight 1 for steps 0-500, 0.5
#      to step 1350, then 0.25 with the learning rate halved to 1e-4 (the EMD was far below
#      GPIS's while the validation Chamfer stayed above phase 2's: the weight was lowered);
#      stopped at step 9500 of its 12000-step schedule and exported as runs/actor_net_families/phase3.pt
#      (the weights shipped before phase 4).
#   4. a fresh run (runs/actor_net_toponly) started from phase 3's weights, 5000 steps at 1e-4
#      (BN over 1000 steps, seed 2): phase 3's data with a quarter of the tactile-like inputs
#      covering only the top of the object (above 30 to 60 % of its height), as NBT's clouds of
#      the wine glass do. Chosen over phase 3's file because it scored better in every group of
#      `benchmarks reconstruction` (test objects and held-out families, each reach, explored clouds).
#      Exported as runs/actor_net_toponly/phase4.pt (the weights shipped up to version 0.2.2).
#   5. a fresh run (runs/actor_net_categories) started from phase 4's weights, told the category
#      (--category-conditioning: a learned vector per category, zero at the start, at 20 times the
#      learning rate; a quarter of the samples shown as "unknown"), phase 4's data at 600
#      instances per category, seed 3: 10400 steps at 1e-4, then 4000 at 1e-5. Chosen over phase
#      4's file and six other fine-tunes by the reconstruction benchmark (see the README's Results).
#      Exported as runs/actor_net_categories/phase5.pt (the weights shipped up to version 0.3.1).
#   6. a fresh run (runs/actor_net_patches) started from phase 5's weights, 4000 steps at 1e-5
#      (BN over 1000 steps, seed 4): phase 5's data with a quarter of the tactile-like inputs as
#      contact patches (3 to 8 discs of 10 to 25 mm, as touches leave them). Shipped from version
#      0.4.0 with reconstruct's aspect canonicalisation on by default (see the README's Results).
# The paper's schedule (TrainConfig's defaults: 1e-4 constant, BN over 2e5 steps) would take
# about 20 h here. Batches are generated from the seed (seed, rank, step): the run is
# deterministic on one thread, and an interrupted phase continues with --resume (running
# this script again resumes the phase it stopped in).
# Environment: RUN (phases 1-2), RUN3 (phase 3), RUN4 (phase 4), RUN5 (phase 5), RUN6 (phase 6), OUT (weights file), PYTHON_BIN
# (venv bin), STEPS3 (phase 3's steps).
set -euo pipefail
cd "$(dirname "$0")/.."

RUN=${RUN:-runs/actor_net}
RUN3=${RUN3:-runs/actor_net_families}
OUT=${OUT:-models/reconstruction/actor_net.pt}
BIN=${PYTHON_BIN:-.venv/bin}
RUN4=${RUN4:-runs/actor_net_toponly}
RUN5=${RUN5:-runs/actor_net_categories}
RUN6=${RUN6:-runs/actor_net_patches}
STEPS3=${STEPS3:-9500}  # phase 3 stopped at 9500; its schedule runs to 12000
export OMP_NUM_THREADS=1
SCHEDULE=(--lr 1e-3 --lr-drop-at 8000 --bn-decay-steps 8000 --seed 0 --threads 1 --no-progress)
PARAMETRIC=(--generator parametric --instances-per-category 200)
NOTE="Phase 1 (steps 0-10000) used the parametric generator alone, inputs normalised by their own box and \
tactile-like inputs from 4 mm up; its learning rate dropped to 1e-4 at step 8000 because with a constant 1e-3 \
the training loss rose from 5.6 (steps 3000-3500) to 7.3 (steps 4000-4500). Phase 2 (steps 10000-16000) \
fine-tuned with the floor normalisation and tactile-like inputs above 4-45 mm: explored clouds never reach an \
object's lowest 3-4 cm. Phase 3 is a fresh run started from phase 2's weights on the generator families with \
the even-coverage term, weighted 1 up to step 500, 0.5 up to step 1350 and 0.25 after it, with the learning \
rate halved to 1e-4 at step 1350 (the EMD was far below GPIS's while the validation Chamfer stayed above \
phase 2's, so the weight was lowered twice). Phase 3 ran to step 9500 of its 12000-step schedule, over three \
sessions, each resuming its checkpoint; its periodic validation Chamfer (every 500 steps) was 9.57 mm at \
step 2000 and 8.88 mm at step 9500 on the instance split, the lowest of the run, and 11.31 and 10.29 mm on the \
held-out families; it was shipped at step 9500 (phase3.pt). Phase 4 is a fresh run from \
phase 3's weights, 5000 steps at 1e-4 with a quarter of the tactile-like inputs covering only the top 40 to 70 % \
of the object, in one session while the machine ran episodes beside it; on the run's validation sets (which \
hold such inputs too) phase 3's file scored 9.18 mm on the instance split and 10.78 mm on the held-out \
families, phase 4's 8.75 and 10.13 (both exported, recalibrated BN), and it scored better than phase 3's in \
every group of the reconstruction benchmark (the quick protocol: 2 clouds, approximate EMD), the explore \
job's clouds most (10.37 against 12.60 mm)."
NOTE5="Phase 5 is a fresh run from phase 4's weights (runs/actor_net_toponly/phase4.pt, \
shipped up to version 0.2.2) that tells the network the category: a learned vector per category added to the \
global feature, zero at the start (so the run first answers as phase 4 does), learned at 20 times the base rate \
(at the base rate a first, stopped run's vectors were still small beside the feature's spread between \
inputs after 4000 steps), a quarter of the samples shown as unknown (code 0, what reconstruct passes for no \
category); phase 4's data at 600 instances per category; 10400 steps at 1e-4, then 4000 at 1e-5 (the run was \
measured at step 10400, then resumed with the drop, which equals one run with both). It was chosen among seven \
fine-tunes of phase 4 (scale augmentation 0.9-1.1 or 0.7-1.4, contact-patch inputs, with and without the \
category, with and without the drop) by the reconstruction benchmark on the test objects, the held-out families \
and the explore job's clouds, so those figures favour it; against phase 4's file it is lower in mean Chamfer and \
EMD in every group of the README's comparison (bench_reconstruction --weights-ab)."
AB="Choice of the coverage term (a 400-step fine-tune of phase 2's weights per loss, learning rate 1e-4, 400 \
instances per category, 96 validation inputs per split; EMD by the block-exact approximation; measured by the \
logic of python -m benchmarks.tune_coverage_loss on an earlier version of the freeform generator, before the \
shoulder of flattened bodies was eased with the radius): phase 2's weights CD 9.52 / EMD 24.39 mm on the \
instance split and 12.13 / 24.56 mm on the family split; Chamfer only 9.72 / 21.99 and 11.52 / 22.30; Chamfer \
+ sliced 1-Wasserstein (weight 1) 10.50 / 13.34 and 11.96 / 14.32. The sliced term cut the EMD by 40 % for a \
few per cent of Chamfer, at 20 % more time per step; PU-Net repulsion (--repulsion-weight) is implemented but \
was not compared for lack of CPU time, and geomloss was not tried: a tensorised Sinkhorn on 8 x 2048 x 2048 \
costs would take longer on this CPU than the rest of a training step."
NOTE6="Phase 6 (this card's run) is a fresh run from phase 5's weights (runs/actor_net_categories/phase5.pt, \
shipped in versions 0.3.0 and 0.3.1), 4000 steps at 1e-5 with BN over 1000 steps, seed 4, on phase 5's data with a \
quarter of the tactile-like inputs replaced by contact patches: 3 to 8 discs of 10 to 25 mm radius on the reachable \
surface, as the gripper's pads leave them. It was measured against phase 5's file by bench_reconstruction \
--weights-ab and the targets' command, on the test objects, the held-out families and the explore job's clouds, \
with reconstruct's aspect canonicalisation off and on (see the README's Results), so those figures favour it; it \
ships with the canonicalisation on by default (one turn), the setting with which it met the most targets."
EXPLORED="The explore job's clouds: one NBT episode of 20 actions per test object (seed 0), 21 to 221 points \
(bottle_2 21, detergent 28, spray 26; on bottle_2 8 of the 13 first touches and every pinch were blocked by \
the finger's web below the pads), cut to 100-120 points where larger."

if [[ ! -f "$RUN/phase2.pt" ]]; then
    "$BIN/actor-drake" train --out "$RUN" --steps 10000 "${SCHEDULE[@]}" "${PARAMETRIC[@]}" \
        --no-floor-normalization --tactile-reach-floor 0.004 0.004
    "$BIN/actor-drake" train --out "$RUN" --resume --steps 16000 "${SCHEDULE[@]}" "${PARAMETRIC[@]}" \
        --export "$RUN/phase2.pt"
fi

PHASE3=(--out "$RUN3" --lr 2e-4 --lr-drop-factor 0.5 --bn-decay-steps 2000 --seed 1 --threads 1 --no-progress
        --instances-per-category 600 --family-val-instances-per-category 8 --scale-augmentation 0.9 1.1
        --max-tilt 0.05)
step_of() { "$BIN/python" -c "import torch; print(torch.load('$RUN3/checkpoint.pt', weights_only=False)['step'])"; }
if [[ ! -f "$RUN3/phase3.pt" ]]; then
    if [[ ! -f "$RUN3/checkpoint.pt" ]]; then
        "$BIN/actor-drake" train "${PHASE3[@]}" --steps 500 --sliced-wasserstein-weight 1.0 \
            --init-weights "$RUN/phase2.pt"
    fi
    if (( $(step_of) < 1350 )); then
        "$BIN/actor-drake" train "${PHASE3[@]}" --resume --steps 1350 --sliced-wasserstein-weight 0.5
    fi
    "$BIN/actor-drake" train "${PHASE3[@]}" --resume --steps "$STEPS3" --lr-drop-at 1350 8000 \
        --sliced-wasserstein-weight 0.25 --export "$RUN3/phase3.pt"
fi

PHASE4=(--out "$RUN4" --steps 5000 --lr 1e-4 --bn-decay-steps 1000 --seed 2 --threads 1 --no-progress
        --instances-per-category 600 --family-val-instances-per-category 8 --scale-augmentation 0.9 1.1
        --max-tilt 0.05 --sliced-wasserstein-weight 0.25 --tactile-top-only 0.25 0.3 0.6 --export "$RUN4/phase4.pt")
if [[ ! -f "$RUN4/phase4.pt" ]]; then
    if [[ -f "$RUN4/checkpoint.pt" ]]; then
        "$BIN/actor-drake" train "${PHASE4[@]}" --resume
    else
        "$BIN/actor-drake" train "${PHASE4[@]}" --init-weights "$RUN3/phase3.pt"
    fi
fi

PHASE5=(--out "$RUN5" --steps 14400 --lr 1e-4 --lr-drop-at 10400 --bn-decay-steps 1000 --seed 3 --threads 1
        --no-progress --instances-per-category 600 --family-val-instances-per-category 8 --scale-augmentation 0.9 1.1
        --max-tilt 0.05 --sliced-wasserstein-weight 0.25 --tactile-top-only 0.25 0.3 0.6 --category-conditioning
        --export "$RUN5/phase5.pt")
if [[ ! -f "$RUN5/phase5.pt" ]]; then
    if [[ -f "$RUN5/checkpoint.pt" ]]; then
        "$BIN/actor-drake" train "${PHASE5[@]}" --resume
    else
        "$BIN/actor-drake" train "${PHASE5[@]}" --init-weights "$RUN4/phase4.pt"
    fi
fi

PHASE6=(--out "$RUN6" --steps 4000 --lr 1e-5 --bn-decay-steps 1000 --seed 4 --threads 1 --no-progress
        --instances-per-category 600 --family-val-instances-per-category 8 --scale-augmentation 0.9 1.1
        --max-tilt 0.05 --sliced-wasserstein-weight 0.25 --tactile-top-only 0.25 0.3 0.6 --tactile-patches 0.25
        --category-conditioning --export "$RUN6/phase6.pt")
if [[ -f "$RUN6/checkpoint.pt" ]]; then
    "$BIN/actor-drake" train "${PHASE6[@]}" --resume
else
    "$BIN/actor-drake" train "${PHASE6[@]}" --init-weights "$RUN5/phase5.pt"
fi
cp "$RUN6/phase6.pt" "$OUT"

# Robot-explored clouds (one NBT episode per object, seed 0; 1 to 3 min each).
"$BIN/python" -m benchmarks.explored_clouds --out out/explored
"$BIN/python" -m benchmarks.bench_reconstruction --quick --reaches robot base top --weights "$OUT" \
    --explored out/explored --json "$RUN6/bench_reconstruction.json"

"$BIN/python" scripts/make_model_card.py --run "$RUN6" --weights "$OUT" \
    --bench "$RUN6/bench_reconstruction.json" --out "$(dirname "$OUT")/MODEL_CARD.md" --note "$NOTE" \
    --note "$NOTE5" --note "$NOTE6" --note "$AB" --note "$EXPLORED" --init-weights "$RUN5/phase5.pt" \
    --earlier 44900 397 "phases 1 to 5 (see the note below): 16000 steps in 79 min on the parametric generator, then 9500 in 125 min on the generator families, 5000 in 76 min with top-only inputs and 14400 in 117 min told the category"
