#!/usr/bin/env bash
# Brings up the CAN interfaces of an ilcan robot PC (run as root, e.g. from the systemd unit's
# ExecStartPre=+ or a separate oneshot unit). NOT TESTED ON REAL HARDWARE — see
# docs/deployment.md.
#
#   setup-can.sh [--bitrate B] [--dbitrate D] [--txqueuelen N] [--restart-ms M] can0 [can1 ...]
#
# Classic CAN: `ip link set canX type can bitrate B restart-ms M`. With --dbitrate the link is
# CAN FD (`fd on dbitrate D`). txqueuelen: the default of 10 makes write() fail with ENOBUFS
# as soon as one cycle's frames queue up behind a busy bus; 1000 gives room (ilcan counts any
# ENOBUFS that still happens). restart-ms: automatic recovery from bus-off after M ms (the
# controller still sees the bus-off error frame and stops the robot).
set -euo pipefail

bitrate=1000000
dbitrate=
txqueuelen=1000
restart_ms=100
ifaces=()
while (($#)); do
  case $1 in
    --bitrate) bitrate=${2:?}; shift 2 ;;
    --dbitrate) dbitrate=${2:?}; shift 2 ;;
    --txqueuelen) txqueuelen=${2:?}; shift 2 ;;
    --restart-ms) restart_ms=${2:?}; shift 2 ;;
    -h | --help) sed -n '2,13p' "$0"; exit 0 ;;
    -*) echo "setup-can: unknown option $1" >&2; exit 2 ;;
    *) ifaces+=("$1"); shift ;;
  esac
done
((${#ifaces[@]})) || { echo "setup-can: name at least one interface (can0 ...)" >&2; exit 2; }

for dev in "${ifaces[@]}"; do
  [[ -e /sys/class/net/$dev ]] || { echo "setup-can: no interface $dev" >&2; exit 1; }
  ip link set "$dev" down
  if [[ -n $dbitrate ]]; then
    ip link set "$dev" type can bitrate "$bitrate" dbitrate "$dbitrate" fd on \
      restart-ms "$restart_ms"
  else
    ip link set "$dev" type can bitrate "$bitrate" restart-ms "$restart_ms"
  fi
  ip link set "$dev" txqueuelen "$txqueuelen" up
  echo "setup-can: $dev up: bitrate $bitrate${dbitrate:+ dbitrate $dbitrate (FD)}," \
    "txqueuelen $txqueuelen, restart-ms $restart_ms"
  ip -details link show "$dev" | sed 's/^/  /'
done
