#!/usr/bin/env bash
# Run a command inside a private network namespace with only loopback, so no DDS or CAN-over-UDP
# traffic leaves the machine: unshare -rn, lo up, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a
# per-run ROS_DOMAIN_ID. Where the kernel refuses user namespaces it falls back to those two
# settings alone and says so (set KBCRANE_REQUIRE_NETNS=1 to make that an error instead).
# KBCRANE_NETNS_KEEP_CAPS=1, when run as root: a network namespace only (unshare -n, no user
# namespace), the same loopback-only isolation, but the processes keep root's CAP_SYS_NICE, so a
# node's rt_priority (SCHED_FIFO) is granted as on a tuned robot PC. Inside a user namespace
# (unshare -rn) the kernel refuses SCHED_FIFO. Used by bench/bench_control.py --rt-priority.
#   scripts/isolated.sh CMD [ARGS...]
set -euo pipefail
if [ $# -eq 0 ]; then echo "usage: $0 CMD [ARGS...]" >&2; exit 2; fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}"
# Already inside a namespace whose only link is loopback: nothing to do.
if [ "$(ip -o link 2>/dev/null | awk -F': ' '{print $2}' | tr '\n' ' ')" = "lo " ]; then
  export KBCRANE_NETNS=1
  exec "$@"
fi
unshare_flags="-rn"
if [ "${KBCRANE_NETNS_KEEP_CAPS:-0}" = "1" ] && [ "$(id -u)" = "0" ] && unshare -n true 2>/dev/null; then
  unshare_flags="-n"
fi
if unshare "$unshare_flags" true 2>/dev/null; then
  export KBCRANE_NETNS=1
  # The multicast route lets python-can's udp_multicast buses (CAN between processes) join their
  # group on loopback; DDS needs only lo up.
  exec unshare "$unshare_flags" sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec "$@"' sh "$@"
fi
if [ "${KBCRANE_REQUIRE_NETNS:-0}" = "1" ]; then
  echo "[isolated] this kernel refuses network namespaces (unshare -rn) and KBCRANE_REQUIRE_NETNS=1" >&2
  exit 1
fi
echo "[isolated] WARNING: no private network namespace here (unshare -rn refused);" \
     "falling back to ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, ROS_DOMAIN_ID=$ROS_DOMAIN_ID" >&2
export KBCRANE_NETNS=0
exec "$@"
