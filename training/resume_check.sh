#!/bin/bash
# The shipped config run once through (runs/resume/u) and once killed with SIGKILL after its third
# periodic checkpoint, then resumed with train.py --resume (runs/resume/r); compare them with
#   python training/evaluate.py --policy runs/resume/u --policy runs/resume/r --conditions nominal robust
cd "$(dirname "$0")/.."
mkdir -p runs/resume
CK=${CK:-300000}
.venv/bin/python training/train.py --config training/configs/residual_ppo.yaml --set checkpoint_every=$CK \
    --out runs/resume/u --no-progress > runs/resume/u.log 2>&1
.venv/bin/python training/train.py --config training/configs/residual_ppo.yaml --set checkpoint_every=$CK \
    --out runs/resume/r --no-progress > runs/resume/r.log 2>&1 &
pid=$!
# kill after the third periodic checkpoint (900k timesteps) is complete
while kill -0 $pid 2>/dev/null; do
  n=$(ls -d runs/resume/r/logs/checkpoints/step_* 2>/dev/null | wc -l)
  if [ "$n" -ge 3 ]; then sleep 7; kill -9 $pid; echo "killed at $(date +%T) after $n checkpoints" >> runs/resume/r.log; break; fi
  sleep 1
done
wait $pid 2>/dev/null
.venv/bin/python training/train.py --resume runs/resume/r --no-progress > runs/resume/r_resumed.log 2>&1
echo finished > runs/resume/done
