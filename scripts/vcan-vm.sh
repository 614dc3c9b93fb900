#!/usr/bin/env bash
# Runs a command with virtual CAN buses up, against a real Linux SocketCAN, and returns its
# exit status.
#
#   scripts/vcan-vm.sh [--buses N] [--fd-buses M] [--timeout S] [--rw DIR]... -- command args...
#   scripts/vcan-vm.sh --prepare       # only fetch/build the VM files (a CI cache step)
#
# The command sees vcan0..vcan{N-1} (classic CAN, mtu 16, default N=2) and vcanfd0..vcanfd{M-1}
# (CAN FD, mtu 72, default M=1), the caller's environment and working directory; its stdout and
# stderr both arrive on our stdout. It gets ILCAN_VCAN_RUNNER=native|vm, e.g. to report rather
# than assert deadlines under emulation. Exit status: the command's; 124 when it ran past
# --timeout (default 600 s); 125 when the runner itself failed.
#
# Native or VM: the runner decides, the tests never do (ILCAN_VCAN_MODE=auto|native|vm forces).
#   native  The kernel here can create a vcan: the command runs in a network and PID namespace
#           of its own (as root, or else in an unprivileged user namespace), so parallel tests
#           get private buses and whatever the command leaves running dies with it.
#   vm      The kernel here has no CAN (our dev and CI machines). Boot Debian's stock kernel
#           under QEMU software emulation with a busybox initramfs, mount the host's root over
#           9p and switch into it: the host's own binaries then run unchanged against the guest
#           kernel's SocketCAN. Writable there, and shared with the host: the working directory
#           and every --rw DIR (no FIFOs or sockets in these: QEMU's 9p cannot make them). /tmp
#           shows the host's, but what the guest writes there stays in the guest (so parallel
#           guests, whose PIDs repeat, never clash); so does a $TMPDIR outside those. The rest
#           is read-only; /run and /dev/shm are private tmpfs. The command runs as root.
#
# VM files: ILCAN_VM_CACHE (default ${XDG_CACHE_HOME:-$HOME/.cache}/ilcan-vm) keeps the kernel
# .deb, the kernel and the initramfs, made only when missing; delete it to move to a newer
# kernel. ILCAN_VM_KERNEL_PKG picks the kernel package (default: the one linux-image-amd64
# depends on); ILCAN_VM_MEM sets the guest memory in MiB (default 1024); ILCAN_VM_VERBOSE=1
# prints the guest console afterwards; ILCAN_VM_ACCEL=kvm where KVM works (here it aborts).
set -euo pipefail

readonly prog=vcan-vm
die() {
  echo "$prog: $*" >&2
  exit 125
}
usage() {
  sed -n '2,/^set -euo/{/^set -euo/d;s/^# \{0,1\}//;p}' "$0" >&2
  exit 125
}

# --- arguments ---------------------------------------------------------------------------------
buses=2
fd_buses=1
timeout_s=600
prepare=0
rw_dirs=()
while (($#)); do
  case $1 in
    --buses) buses=${2:?}; shift 2 ;;
    --fd-buses) fd_buses=${2:?}; shift 2 ;;
    --timeout) timeout_s=${2:?}; shift 2 ;;
    --rw) rw_dirs+=("${2:?}"); shift 2 ;;
    --prepare) prepare=1; shift ;;
    --) shift; break ;;
    -h | --help) usage ;;
    *) echo "$prog: unknown option '$1' (the command goes after --)" >&2; usage ;;
  esac
done
[[ $buses =~ ^[0-9]+$ && $fd_buses =~ ^[0-9]+$ ]] || die "--buses and --fd-buses take a count"
[[ $timeout_s =~ ^[1-9][0-9]*$ ]] || die "--timeout takes a positive number of seconds"
((prepare || $#)) || usage
# A missing program would otherwise show up as a puzzling 127 from inside the guest.
((prepare)) || command -v -- "$1" >/dev/null || die "command not found: $1"

timed_out() {
  echo "$prog: TIMEOUT: '$*' did not finish within ${timeout_s} s ($mode); killed." >&2
  exit 124
}

# --- native: this kernel has SocketCAN ---------------------------------------------------------
# Sets ns= to the namespace command and tells whether a vcan can be made inside it.
native_ns() {
  if (($(id -u) == 0)); then
    ns=(unshare --net --pid --fork --kill-child)
  else
    ns=(unshare --map-root-user --net --pid --fork --kill-child)
  fi
  "${ns[@]}" ip link add dev ilcanprobe0 type vcan 2>/dev/null
}

# Runs inside the namespace: the buses, then the command. mtu 16 makes a vcan classic (it is
# born FD-capable, mtu 72). The command is not exec'd: PID 1 of a namespace ignores signals it
# has no handler for, and the command should not behave so.
# shellcheck disable=SC2016 # expanded by the inner bash
native_inner='
  bus() {
    ip link add dev "$1" type vcan && ip link set dev "$1" mtu "$2" up ||
      { echo "vcan-vm: cannot set up $1" >&2; exit 125; }
  }
  ip link set dev lo up
  for ((i = 0; i < ILCAN_VCAN_BUSES; i++)); do bus "vcan$i" 16; done
  for ((i = 0; i < ILCAN_VCAN_FD_BUSES; i++)); do bus "vcanfd$i" 72; done
  unset ILCAN_VCAN_BUSES ILCAN_VCAN_FD_BUSES
  "$@"
'

run_native() {
  local rc=0 start=$SECONDS
  # SIGKILL: unshare ignores SIGTERM; killing it takes the whole PID namespace along.
  ILCAN_VCAN_RUNNER=native ILCAN_VCAN_BUSES=$buses ILCAN_VCAN_FD_BUSES=$fd_buses \
    timeout --signal=KILL "$timeout_s" "${ns[@]}" bash -c "$native_inner" ilcan-vcan "$@" ||
    rc=$?
  ((rc != 137 || SECONDS - start < timeout_s)) || timed_out "$@"
  exit "$rc"
}

mode=${ILCAN_VCAN_MODE:-auto}
case $mode in
  auto) if native_ns; then mode=native; else mode=vm; fi ;;
  native) native_ns || die "ILCAN_VCAN_MODE=native, but 'ip link add type vcan' fails here" ;;
  vm) ;;
  *) die "ILCAN_VCAN_MODE must be auto, native or vm, not '$mode'" ;;
esac
if [[ $mode == native ]]; then
  ((!prepare)) || exit 0 # nothing to prepare
  run_native "$@"
fi

# --- vm: the cached kernel and initramfs -------------------------------------------------------
cache=${ILCAN_VM_CACHE:-${XDG_CACHE_HOME:-${HOME:-/tmp}/.cache}/ilcan-vm}

# Modules the guest loads, their dependencies found from the .ko files: SocketCAN and vcan,
# virtio 9p for the host file system, a virtio serial port for the command's output, overlayfs
# for /tmp. All else the guest needs is built into Debian's kernel.
readonly want_modules=(can-raw can-bcm can-isotp vcan virtio_pci 9pnet_virtio 9p virtio_console
  overlay)

as_root() {
  if (($(id -u) == 0)); then
    "$@"
  elif command -v sudo >/dev/null; then
    sudo -n "$@"
  else
    echo "$prog: need root for: $*" >&2
    return 1
  fi
}

# The versioned package behind the linux-image-amd64 metapackage, e.g. linux-image-6.1.0-58-amd64.
kernel_pkg_from_apt() {
  { apt-cache show --no-all-versions linux-image-amd64 2>/dev/null || true; } |
    sed -n 's/^Depends:.*\(linux-image-[0-9][^ ,]*\).*/\1/p' | head -n 1
}

# apt-get download into $1. Once more after 'apt-get update' when the package lists are missing
# (a fresh machine) or stale (the security archive drops superseded kernels: a 404).
download_kernel_deb() {
  local dir=$1 pkg=${ILCAN_VM_KERNEL_PKG:-} attempt
  for attempt in 1 2; do
    [[ -n $pkg ]] || pkg=$(kernel_pkg_from_apt)
    # apt warns that root downloads outside its sandbox user; harmless here.
    if [[ -n $pkg ]] && (cd "$dir" && apt-get download -q "$pkg" 2>&1 |
      { grep -v '^W: Download is performed unsandboxed' || true; } >&2); then
      compgen -G "$dir/${pkg}_*.deb" >/dev/null && return 0
    fi
    ((attempt == 1)) || break
    echo "$prog: updating the package lists" >&2
    as_root apt-get update -q >&2 || break
    pkg=${ILCAN_VM_KERNEL_PKG:-}
  done
  die "cannot download ${pkg:-the kernel package behind linux-image-amd64} from the Debian archive"
}

# Prints the .ko file of each wanted module and of its dependencies, dependencies first.
module_load_order() {
  local f name m
  declare -gA ko_path=() ko_done=()
  while IFS= read -r f; do
    name=${f##*/}
    name=${name%.ko}
    ko_path[${name//-/_}]=$f # module names treat - and _ alike
  done < <(find "$1/kernel" -name '*.ko')
  for m in "${want_modules[@]}"; do visit_module "$m"; done
}
visit_module() {
  local key=${1//-/_} deps dep
  [[ -z ${ko_done[$key]:-} ]] || return 0
  [[ -n ${ko_path[$key]:-} ]] || die "module $1 is not in this kernel package"
  ko_done[$key]=1
  # The .modinfo section holds "depends=a,b" (no kmod needed on the host).
  deps=$(tr '\0' '\n' <"${ko_path[$key]}" | sed -n 's/^depends=//p' | head -n 1)
  for dep in ${deps//,/ }; do visit_module "$dep"; done
  echo "${ko_path[$key]}"
}

# QEMU boots an uncompressed ELF kernel directly (PVH entry). That skips the firmware's real
# mode setup and the in-guest xz decompression: about 3 s less per boot under emulation.
# Debian's bzImage is an xz stream behind a setup header; if that ever changes, boot it as is.
extract_vmlinux() {
  local bzimage=$1 out=$2 offset
  offset=$(LC_ALL=C grep -obUaP '\xFD7zXZ\x00' "$bzimage" | head -n 1 | cut -d: -f1 || true)
  if [[ -n $offset ]] &&
    xz -dc --single-stream <(tail -c "+$((offset + 1))" "$bzimage") >"$out" 2>/dev/null &&
    [[ $(head -c 4 "$out") == $'\x7fELF' ]]; then
    return 0
  fi
  echo "$prog: note: booting the compressed kernel (is xz missing?), some 3 s slower a run" >&2
  cp "$bzimage" "$out"
}

# The guest's /init: what every run needs. What one run needs comes from the host as
# /ilcan/guest.sh (written below), so a change there never means a new initramfs.
read -r -d '' guest_init <<'EOF' || true
#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
for m in $(cat /lib/modules/order); do
  insmod "/lib/modules/$m" || echo "init: insmod $m failed"
done
echo "init: modules loaded at $(cut -d' ' -f1 /proc/uptime) s"
o=trans=virtio,version=9p2000.L,msize=262144
mount -t 9p -o "$o,ro,cache=loose" host /host &&
  mount -t 9p -o "$o,cache=mmap" ilcanrun /ilcan &&
  exec sh /ilcan/guest.sh
echo "init: cannot mount the host file systems"
poweroff -f
EOF

# Sets kernel= and initrd= to the cached files, making whatever is missing. Under a lock: on a
# fresh machine, ctest -j starts several runners at once.
prepare_vm_files() {
  mkdir -p "$cache" || die "cannot create the cache folder $cache"
  exec 9>"$cache/lock" || die "cannot write to the cache folder $cache"
  flock -w 900 9 || die "timed out waiting for the lock on $cache"
  rm -rf "$cache"/download.* "$cache"/build.* # left by a runner that was killed

  local pkg deb
  pkg=${ILCAN_VM_KERNEL_PKG:-$(cat "$cache/kernel-package" 2>/dev/null || true)}
  deb=$(compgen -G "$cache/${pkg:-none}_*.deb" | head -n 1 || true)
  if [[ -z $deb ]]; then
    echo "$prog: fetching the guest kernel into $cache (once)" >&2
    local dl
    dl=$(mktemp -d "$cache/download.XXXXXX")
    chmod 755 "$dl" # lets apt's _apt user write there
    download_kernel_deb "$dl"
    deb=$(compgen -G "$dl/*.deb" | head -n 1)
    pkg=${deb##*/}
    pkg=${pkg%%_*}
    mv "$deb" "$cache/"
    rm -rf "$dl"
    deb=$cache/${deb##*/}
    [[ -n ${ILCAN_VM_KERNEL_PKG:-} ]] || echo "$pkg" >"$cache/kernel-package"
  fi

  # Named after what goes in, so an edit of /init or of the module list makes a new one.
  local hash
  hash=$(printf '%s\n' "$guest_init" "${want_modules[@]}" | sha256sum | cut -c1-12)
  kernel=$cache/$pkg.vmlinux
  initrd=$cache/$pkg.initrd-$hash.gz
  if [[ ! -s $kernel || ! -s $initrd ]]; then
    echo "$prog: building the guest kernel and initramfs ($pkg)" >&2
    local work moddir busybox linkage ko
    work=$(mktemp -d "$cache/build.XXXXXX")
    dpkg -x "$deb" "$work/deb" || die "cannot unpack $deb"
    moddir=$(compgen -G "$work/deb/lib/modules/*" | head -n 1)
    local root=$work/root
    mkdir -p "$root"/{bin,dev,proc,sys,host,ilcan,lib/modules}
    busybox=$(command -v busybox) || die "busybox is missing (Debian package busybox-static)"
    # The initramfs has no libraries: only the static build will do.
    linkage=$(LC_ALL=C ldd "$busybox" 2>&1 || true)
    [[ $linkage == *"not a dynamic"* || $linkage == *"statically linked"* ]] ||
      die "$busybox is dynamically linked; install busybox-static"
    cp "$busybox" "$root/bin/busybox"
    module_load_order "$moddir" >"$work/order"
    while IFS= read -r ko; do
      cp "$ko" "$root/lib/modules/"
      echo "${ko##*/}" >>"$root/lib/modules/order"
    done <"$work/order"
    printf '%s\n' "$guest_init" >"$root/init"
    chmod 755 "$root/init"
    (cd "$root" && find . | cpio -o -H newc --quiet | gzip -1) >"$work/initrd.gz"
    extract_vmlinux "$(compgen -G "$work/deb/boot/vmlinuz-*" | head -n 1)" "$work/vmlinux"
    mv "$work/vmlinux" "$kernel"
    rm -f "$cache/$pkg".initrd-*.gz # made by an older version of this script
    mv "$work/initrd.gz" "$initrd"
    rm -rf "$work"
  fi
  exec 9>&-
}

command -v qemu-system-x86_64 >/dev/null ||
  die "qemu-system-x86_64 is missing (Debian package qemu-system-x86; see scripts/setup.sh)"
prepare_vm_files
((!prepare)) || exit 0

# --- vm: one run -------------------------------------------------------------------------------
run=$(mktemp -d "${TMPDIR:-/tmp}/ilcan-vm.XXXXXX")
qemu_pid=
# shellcheck disable=SC2317 # called by the trap
cleanup() {
  [[ -z $qemu_pid ]] || kill "$qemu_pid" 2>/dev/null || true
  rm -rf "$run"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# Quotes $1 for sh: it's -> 'it'\''s'.
shq() { printf "'%s'" "${1//\'/\'\\\'\'}"; }

# Shared writable folders: the working directory (unless /) and --rw. A folder inside another
# one is dropped, so the guest can mount them in any order.
cwd=$(pwd -P)
candidates=(${rw_dirs[@]+"${rw_dirs[@]}"})
[[ $cwd == / ]] || candidates+=("$cwd")
rw=()
for d in "${candidates[@]}"; do
  [[ -d $d ]] || die "--rw $d: no such folder"
  rw+=("$(cd "$d" && pwd -P)")
done
mapfile -t rw < <(printf '%s\n' "${rw[@]}" | sort -u |
  awk '{ for (i = 1; i <= n; i++) if (kept[i] == "/" || index($0 "/", kept[i] "/") == 1) next
         kept[++n] = $0; print }')

# A $TMPDIR outside /tmp and the shared folders gets a private tmpfs, as /tmp does.
tmpdir_mount=""
if [[ -n ${TMPDIR:-} && -d $TMPDIR ]]; then
  tmpdir=$(cd "$TMPDIR" && pwd -P)
  shared=0
  for d in /tmp "${rw[@]}"; do
    [[ $d != / && $tmpdir/ != "$d"/* ]] || shared=1
  done
  ((shared)) || tmpdir_mount="mkdir -p /host$(shq "$tmpdir") 2>/dev/null;
mount -t tmpfs tmpdir /host$(shq "$tmpdir") || fail 'cannot mount a tmpfs on \$TMPDIR'"
fi

# The buses, by busybox's ip in the guest (mtu 16 makes a vcan classic, as in native_inner).
bus_setup="ip link set dev lo up"$'\n'
for ((i = 0; i < buses + fd_buses; i++)); do
  if ((i < buses)); then dev=vcan$i mtu=16; else dev=vcanfd$((i - buses)) mtu=72; fi
  bus_setup+="ip link add dev $dev type vcan && ip link set dev $dev mtu $mtu up ||"
  bus_setup+=" fail 'cannot set up $dev'"$'\n'
done

# QEMU option values double their commas.
host_fs="local,path=/,mount_tag=host,security_model=none,readonly=on,multidevs=remap"
qemu_fs=(-virtfs "local,path=${run//,/,,},mount_tag=ilcanrun,security_model=none")
mounts=""
for i in "${!rw[@]}"; do
  d=${rw[$i]}
  if [[ $d == / ]]; then # --rw /: the whole host, then
    host_fs=${host_fs/,readonly=on/}
    mounts+="mount -o remount,rw /host || fail 'cannot make / writable'"$'\n'
    continue
  fi
  qemu_fs+=(-virtfs "local,path=${d//,/,,},mount_tag=rw$i,security_model=none,multidevs=remap")
  # mkdir: under the guest's tmpfs /run a folder need not exist yet.
  mounts+="mkdir -p /host$(shq "$d") 2>/dev/null;"
  mounts+=" mount -t 9p -o \$o,cache=mmap rw$i /host$(shq "$d")"
  mounts+=" || fail $(shq "cannot mount $d")"$'\n'
done

# The caller's environment, minus what only describes the calling shell.
envs=""
while IFS= read -r -d '' kv; do
  case ${kv%%=*} in PWD | OLDPWD | SHLVL | _ | ILCAN_VCAN_RUNNER) continue ;; esac
  envs+=" $(shq "$kv")"
done < <(env -0)
envs+=" ILCAN_VCAN_RUNNER=vm"
args=""
for a in "$@"; do args+=" $(shq "$a")"; done

# The guest's PID 1 after switch_root, in the host's /bin/sh: it runs the command as a child
# (PID 1 ignores signals it has no handler for, the command should not), writes its status
# where the host finds it and powers off. sysrq needs no binary from any particular place.
# The caller's environment is already in place here, so only builtins are used.
read -r -d '' wrapper <<'EOF' || true
cd "$1" || { echo "vcan-vm (guest): cannot cd to $1"; echo 125 >/run/ilcan-vm/status; }
shift
[ -s /run/ilcan-vm/status ] || { "$@"; echo $? >/run/ilcan-vm/status; }
echo o >/proc/sysrq-trigger
while :; do :; done # till the power goes; no exec, the file systems are going away
EOF

# Runs in the guest as PID 1, with busybox: mounts, buses, then switch_root (not chroot, so
# that user namespaces and the like work as on the host). A virtio serial port carries the
# command's output to our stdout: not a tty (like a pipe natively: no colours, no \r\n) and
# about 100 times faster than an emulated UART. ttyS0 (kernel, these messages) goes to a log
# that is shown on failure.
cat >"$run/guest.sh" <<EOF
out=/dev/null status=/ilcan/status
for p in /sys/class/virtio-ports/*; do
  [ "\$(cat \$p/name 2>/dev/null)" = ilcan.out ] && out=/dev/\${p##*/}
done
fail() {
  echo "guest: \$*"
  echo "$prog (guest): \$*" >\$out
  echo 125 >\$status
  poweroff -f
}
[ \$out != /dev/null ] || fail "no virtio serial port for the output"
o=trans=virtio,version=9p2000.L,msize=262144
mount -t proc proc /host/proc && mount -t sysfs sysfs /host/sys &&
  mount -t devtmpfs devtmpfs /host/dev && mkdir -p /host/dev/pts /host/dev/shm &&
  mount -t devpts devpts /host/dev/pts && mount -t tmpfs shm /host/dev/shm &&
  mount -t tmpfs run /host/run || fail "cannot mount /proc, /sys, /dev or /run"
# What udev would add to a bare devtmpfs; bash's <(...) needs /dev/fd.
ln -s /proc/self/fd /host/dev/fd && ln -s fd/0 /host/dev/stdin && ln -s fd/1 /host/dev/stdout &&
  ln -s fd/2 /host/dev/stderr
# /tmp: the host's files below, the guest's writes in a tmpfs above (FIFOs and sockets work).
mkdir /ovl && mount -t tmpfs ovl /ovl && mkdir /ovl/up /ovl/work && chmod 1777 /ovl/up &&
  mount -t overlay tmp -o lowerdir=/host/tmp,upperdir=/ovl/up,workdir=/ovl/work /host/tmp ||
  fail "cannot set up /tmp"
$tmpdir_mount
$mounts
$bus_setup
mkdir /host/run/ilcan-vm && mount -o move /ilcan /host/run/ilcan-vm || fail "cannot move /ilcan"
status=/host/run/ilcan-vm/status
echo "guest: starting the command at \$(cut -d' ' -f1 /proc/uptime) s" # (console only)
exec env -i$envs switch_root /host /bin/sh -c $(shq "$wrapper") ilcan-vm $(shq "$cwd")$args \\
  </dev/null >\$out 2>&1
fail "switch_root failed"
EOF

# -cpu max: all TCG can emulate (AVX2 since QEMU 7.2), so binaries built for this host's CPU run.
# The status comes back as a file, not as a line in the output that a test could mimic.
# The output goes through a FIFO. We hold a write end too, so that QEMU's open() never waits and
# cat sees the end only when we let go after QEMU is gone. Should our stdout go away (| head),
# the FIFO is still drained: QEMU would spin on the full pipe till the timeout otherwise.
mkfifo "$run/out"
{ cat "$run/out" || cat "$run/out" >/dev/null; } &
cat_pid=$!
exec 8>"$run/out" # waits for cat to open its end
timeout --kill-after=5 "$timeout_s" qemu-system-x86_64 \
  -nodefaults -no-user-config -display none -accel "${ILCAN_VM_ACCEL:-tcg}" \
  -cpu max -smp 2 -m "${ILCAN_VM_MEM:-1024}" \
  -no-reboot -kernel "$kernel" -initrd "$initrd" -append "console=ttyS0 quiet panic=-1" \
  -serial "file:$run/console.log" \
  -device virtio-serial-pci -chardev "file,id=out,path=$run/out" \
  -device virtserialport,chardev=out,name=ilcan.out \
  -virtfs "$host_fs" "${qemu_fs[@]}" </dev/null 2>"$run/qemu.log" 8>&- &
qemu_pid=$!
rc=0
wait "$qemu_pid" || rc=$?
qemu_pid=
exec 8>&-
wait "$cat_pid" || true

show_logs() {
  echo "$prog: --- qemu ---" >&2
  cat "$run/qemu.log" >&2
  echo "$prog: --- guest console (last ${1:-40} lines) ---" >&2
  tail -n "${1:-40}" "$run/console.log" >&2 || true
}
[[ ${ILCAN_VM_VERBOSE:-0} == 0 ]] || show_logs 1000
((rc != 124 && rc != 137)) || timed_out "$@"
if [[ ! -s $run/status ]]; then
  echo "$prog: the guest ended without an exit status (qemu exit $rc)" >&2
  show_logs
  exit 125
fi
status=$(<"$run/status")
[[ $status =~ ^[0-9]+$ ]] || die "unreadable exit status '$status'"
exit "$status"
