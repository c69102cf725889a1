#!/usr/bin/env bash
# One policy-ceiling run of docs/policy_ceiling.md (issue 9): build a play library (if missing), train the
# key/value recipe on it, evaluate its ceiling. One thread throughout (two runs side by side on 2 cores).
#
#   scripts/policy_ceiling_run.sh LIB VARIANT EPISODES RUN [extra lerobot-train args, e.g. --seed=1]
#   scripts/policy_ceiling_run.sh play3000 1 3000 r14_kv_time_8000_play3000_seed1 --seed=1
#   STEPS=16000 scripts/policy_ceiling_run.sh play3000 1 3000 r15_kv_time_16000_play3000   (default 8000 steps)
#
# Everything goes under outputs/ceiling/: LIB (the LeRobotDataset), RUN (the training output), RUN.json (the
# ceiling), logs/. The encoder is the demo's: copy `make demo`'s outputs/demo/s0/encoders to
# outputs/ceiling/demo_encoders first (cp -r outputs/demo/s0/encoders outputs/ceiling/demo_encoders).
set -euo pipefail
lib=$1; variant=$2; episodes=$3; run=$4; shift 4
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1 MUJOCO_GL=egl
steps=${STEPS:-8000}; ckpt=$(printf %06d "$steps")
out=outputs/ceiling; encoder=$out/demo_encoders/vip; mkdir -p $out/logs
if [ ! -f $out/$lib/meta/info.json ]; then
  .venv/bin/python -m dataset_builders.build_play_dataset --out $out/$lib --episodes "$episodes" --variant "$variant" \
    --encoder $encoder --workers 1 > $out/logs/$lib.build.log 2>&1
fi
if [ ! -f $out/$run/checkpoints/$ckpt/pretrained_model/config.json ]; then
  .venv/bin/lerobot-train --policy.type=vip --dataset.repo_id=local/vip_tabletop_play --dataset.root=$out/$lib \
    --policy.device=cpu --policy.push_to_hub=false --policy.encoder_path=$encoder --steps=$steps --batch_size=32 \
    --num_workers=1 --save_freq=$((steps / 2)) --log_freq=500 --wandb.enable=false --seed=0 --output_dir=$out/$run \
    --policy.time_input=true --policy.design=key_value --policy.value_aggregate=mean "$@" > $out/logs/$run.train.log 2>&1
fi
.venv/bin/python -m eval.policy_ceiling --checkpoint $out/$run/checkpoints/$ckpt/pretrained_model --dataset $out/$lib \
  --episodes 50 --draws 50 --conditions oracle_k oracle_1 random library_mean --sweep 0 0.5 1 \
  --json $out/$run.json > $out/logs/$run.ceiling.log 2>&1
echo "done $run: $out/$run.json"
