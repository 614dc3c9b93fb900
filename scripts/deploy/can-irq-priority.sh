#!/usr/bin/env bash
# On a PREEMPT_RT kernel every interrupt handler runs in a thread `irq/<N>-<name>` at
# SCHED_FIFO 50, below a control loop at 80 — so a received TPDO would wait for the loop to
# sleep before the driver even hands it to the socket. Raise the CAN controller's IRQ thread
# above the loop: typical choice CAN IRQ threads 90, ilcan-rt loop 80, other IRQs at 50.
# NOT TESTED ON REAL HARDWARE — see docs/deployment.md.
#
#   can-irq-priority.sh PRIORITY can0 [can1 ...]
set -euo pipefail
prio=${1:?usage: can-irq-priority.sh PRIORITY can0 [can1 ...]}
shift
status=0
for dev in "$@"; do
  # The IRQ thread is named after the interrupt's action name, which for most CAN drivers is
  # the interface (irq/NN-can0); PCIe multi-channel cards may name the card instead.
  pids=$(pgrep -f "^\[?irq/[0-9]+-$dev\]?\$" || true)
  if [[ -z $pids ]]; then
    echo "can-irq-priority: no irq thread for $dev (not a PREEMPT_RT kernel, or the driver" \
      "names its interrupt otherwise: see grep $dev /proc/interrupts)" >&2
    status=1
    continue
  fi
  for pid in $pids; do
    chrt -f -p "$prio" "$pid"
    echo "can-irq-priority: $(cat /proc/"$pid"/comm) (pid $pid) -> SCHED_FIFO $prio"
  done
done
exit $status
