#!/usr/bin/env bash
# Runs a command where a vcan0 interface exists.
#
#   tests/vcan/vm.sh [--direct|--vm] [--counted-clock] -- COMMAND [ARG...]
#
# On a Linux machine whose kernel has vcan (`modprobe vcan` works), the
# command runs directly after vcan0 is created (needs root or CAP_NET_ADMIN).
# On a kernel built without CAN, it boots a small QEMU guest (TCG) with
# Debian's kernel, creates vcan0 there, mounts this machine's root read-only
# over 9p, and runs the command in it, in the current directory, with
# TMPDIR on a private tmpfs (the rest of the tree is read-only). The
# command's output is shown and its exit status returned.
#
# --counted-clock runs the guest on QEMU's instruction-counted clock
# (`-icount`): the guest's time advances by a fixed step per executed
# instruction and jumps ahead while the guest idles, so the host's scheduling
# (TCG threads descheduled for 100 ms and more on a loaded machine) cannot show
# up as latency inside the guest. That is what the real-time cases need under
# emulation: their deadlines and watchdogs then run against a clock that only
# the guest's own work moves. It costs the second vCPU thread.
#
# Needs: qemu-system-x86, busybox-static, cpio (and apt-get download for the
# kernel package the first time). The kernel and initramfs are cached in
# target/vcan-vm.
set -euo pipefail

mode=auto
clock=host
while [[ $# -gt 0 ]]; do
    case "$1" in
        --direct) mode=direct; shift ;;
        --vm) mode=vm; shift ;;
        --counted-clock) clock=counted; shift ;;
        --) shift; break ;;
        *) break ;;
    esac
done
[[ $# -gt 0 ]] || { echo "usage: $0 [--direct|--vm] [--counted-clock] -- COMMAND [ARG...]" >&2; exit 2; }

has_vcan() {
    ip link show vcan0 >/dev/null 2>&1 && return 0
    { modprobe vcan 2>/dev/null || true; } && ip link add dev vcan0 type vcan 2>/dev/null
}

if [[ $mode != vm ]] && has_vcan; then
    ip link set vcan0 up
    exec "$@"
fi
if [[ $mode == direct ]]; then
    echo "$0: this kernel has no vcan (modprobe vcan failed)" >&2
    exit 1
fi

repo=$(cd "$(dirname "$0")/../.." && pwd)
cache=${PAMRIG_VM_CACHE:-$repo/target/vcan-vm}
mkdir -p "$cache"

# Debian's kernel: the package linux-image-amd64 points at the current one.
kernel_package() {
    apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ {print $2; exit}'
}
kpkg=$(kernel_package)
if [[ -z $kpkg ]]; then
    apt-get update -qq >/dev/null 2>&1 || true
    kpkg=$(kernel_package)
fi
[[ -n $kpkg ]] || { echo "$0: cannot tell which kernel package linux-image-amd64 depends on" >&2; exit 1; }
kver=${kpkg#linux-image-}
kroot=$cache/$kver
if [[ ! -f $kroot/boot/vmlinuz-$kver ]]; then
    echo "vm: fetching $kpkg" >&2
    rm -rf "$kroot" "$cache/deb" && mkdir -p "$cache/deb"
    (cd "$cache/deb" && apt-get download "$kpkg" >/dev/null 2>&1)
    dpkg -x "$cache"/deb/"$kpkg"_*.deb "$kroot"
    rm -rf "$cache/deb"
fi

# The initramfs: busybox as /init's shell, the modules for virtio, 9p and vcan.
initrd=$cache/initrd-$kver.cpio
modules="virtio_ring virtio virtio_pci_modern_dev virtio_pci_legacy_dev virtio_pci netfs fscache 9pnet 9pnet_virtio 9p can can-raw can-dev vcan"
if [[ ! -f $initrd || $0 -nt $initrd ]]; then
    work=$(mktemp -d)
    mkdir -p "$work"/{bin,proc,sys,dev,host,modules,out}
    cp /bin/busybox "$work/bin/busybox"
    for m in $modules; do
        ko=$(find "$kroot/lib/modules/$kver" -name "$m.ko" -print -quit)
        [[ -n $ko ]] || { echo "$0: module $m.ko not in $kpkg" >&2; exit 1; }
        cp "$ko" "$work/modules/"
    done
    cat > "$work/init" <<INIT
#!/bin/busybox sh
/bin/busybox --install -s /bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
for m in $modules; do insmod /modules/\$m.ko || echo "vm: insmod \$m failed"; done
mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=512000,cache=loose hostroot /host
mount -t 9p -o trans=virtio,version=9p2000.L,msize=512000 out /out
for d in proc sys dev; do mount --bind /\$d /host/\$d; done
mount -t tmpfs -o size=2g tmpfs /host/run
mkdir -p /host/run/tmp
ip link add dev vcan0 type vcan && ip link set vcan0 up
ip link set lo up
chroot /host /bin/sh /proc/1/root/out/cmd > /out/log 2>&1
echo \$? > /out/rc
sync
poweroff -f
INIT
    chmod +x "$work/init"
    (cd "$work" && find . | cpio -o -H newc --quiet) > "$initrd"
    rm -rf "$work"
fi

out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
{
    echo "cd $(printf '%q' "$PWD") || exit 1"
    echo "export TMPDIR=/run/tmp HOME=/run/tmp PATH=$(printf '%q' "$PATH")"
    for v in $(compgen -e | grep -E '^(PAMRIG_|RUST_|CARGO_TARGET_DIR$)' || true); do
        echo "export $v=$(printf '%q' "${!v}")"
    done
    printf '%q ' "$@"; echo
} > "$out/cmd"

if [[ $clock == counted ]]; then
    # 2^0 ns per instruction: the guest runs as a 1 GHz machine.
    # One vCPU: a second one never comes up under -icount.
    accel=(-accel tcg,thread=single -icount shift=0,align=off,sleep=off -smp 1)
else
    accel=(-accel tcg,thread=multi -smp 2)
fi
# A guest that hangs must not hang CI: at most PAMRIG_VM_TIMEOUT_S on the wall clock.
timeout "${PAMRIG_VM_TIMEOUT_S:-1800}" qemu-system-x86_64 -machine q35 "${accel[@]}" -cpu max -m 2048 \
    -kernel "$kroot/boot/vmlinuz-$kver" -initrd "$initrd" \
    -append "console=ttyS0 quiet loglevel=3 panic=-1 tsc=reliable clocksource=tsc" \
    -nographic -no-reboot -monitor none -serial file:"$out/console" \
    -virtfs local,path=/,mount_tag=hostroot,security_model=passthrough,readonly=on,multidevs=remap \
    -virtfs local,path="$out",mount_tag=out,security_model=passthrough </dev/null >/dev/null ||
    echo "vm: qemu exited with status $? (124: the guest ran past PAMRIG_VM_TIMEOUT_S)" >&2
cat "$out/log" 2>/dev/null || true
if [[ ! -f $out/rc ]]; then
    echo "vm: the guest did not finish; its console:" >&2
    tail -40 "$out/console" >&2 || true
    exit 1
fi
exit "$(cat "$out/rc")"
