# shellcheck shell=bash disable=SC2034 # the variables are for the sourcing scripts
# Shared by tests/vcan-vm/setup and tests/vcan-vm/run (sourced, not executed).
# Settings (all optional, see README.md):
#   HISRIG_VCAN            interface name (default vcan0)
#   HISRIG_VCAN_MODE       auto (default) | native | vm
#   HISRIG_VCAN_VM_CACHE   cache folder (default <cargo target dir>/vcan-vm)

VCAN_VM_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
VCAN_WORKSPACE=$(cd "$VCAN_VM_DIR/../.." && pwd)
VCAN_IFACE=${HISRIG_VCAN:-vcan0}
VCAN_MODE=${HISRIG_VCAN_MODE:-auto}

# Cargo resolves a relative CARGO_TARGET_DIR against the current directory.
_vcan_target_dir=${CARGO_TARGET_DIR:-$VCAN_WORKSPACE/target}
[[ $_vcan_target_dir == /* ]] || _vcan_target_dir=$PWD/$_vcan_target_dir
VCAN_CACHE=${HISRIG_VCAN_VM_CACHE:-$_vcan_target_dir/vcan-vm}
unset _vcan_target_dir

# The guest runs this Debian kernel flavour; setup resolves the versioned
# package (linux-image-6.1.0-NN-amd64) that this metapackage depends on.
VCAN_KERNEL_META=linux-image-amd64
# Host packages the VM path needs (Debian names); the guest sees the host's
# files, so can-utils (candump, cansend) works inside it too.
VCAN_PACKAGES=(qemu-system-x86 busybox-static cpio xz-utils can-utils)
# Kernel modules put into the initramfs and loaded in dependency order:
# virtio transport, console ports and 9p (to share host folders), then CAN.
VCAN_MODULES=(virtio_pci virtio_console 9pnet_virtio 9p can can_raw can_bcm can_gw can_isotp vcan vxcan)

vcan_log() { printf 'vcan-vm: %s\n' "$*" >&2; }

# vcan_die STEP WHAT-TO-DO...
vcan_die() {
    local step=$1
    shift
    printf 'vcan-vm: error: %s\n' "$step" >&2
    local line
    for line in "$@"; do printf 'vcan-vm:   %s\n' "$line" >&2; done
    exit 1
}

case $VCAN_MODE in
auto | native | vm) ;;
*) vcan_die "HISRIG_VCAN_MODE=$VCAN_MODE is not one of auto, native, vm" ;;
esac
if ! [[ $VCAN_IFACE =~ ^[A-Za-z0-9_.-]{1,15}$ ]]; then
    vcan_die "HISRIG_VCAN=$VCAN_IFACE is not a valid interface name (1-15 of A-Z a-z 0-9 _ . -)"
fi

# True when the host kernel provides $VCAN_IFACE itself: it exists and is a
# CAN interface (ARPHRD_CAN = 280), or it can be created as vcan and brought up
# (needs CAP_NET_ADMIN and a kernel with CONFIG_CAN_VCAN). Leaves it up.
vcan_host_native() {
    local type_file=/sys/class/net/$VCAN_IFACE/type
    if [[ -e $type_file ]]; then
        [[ $(<"$type_file") == 280 ]] ||
            vcan_die "HISRIG_VCAN=$VCAN_IFACE names an existing interface that is not CAN" \
                "choose another name (default vcan0)"
    else
        command -v ip >/dev/null 2>&1 || return 1
        if command -v modprobe >/dev/null 2>&1; then
            modprobe -q vcan 2>/dev/null || true
        fi
        ip link add dev "$VCAN_IFACE" type vcan 2>/dev/null || return 1
        # CAN FD MTU (72) so FD frames work too; plain vcan accepts it.
        ip link set dev "$VCAN_IFACE" mtu 72 2>/dev/null || true
    fi
    # IFF_UP is bit 0 of the interface flags.
    if ! (($(<"/sys/class/net/$VCAN_IFACE/flags") & 1)); then
        ip link set dev "$VCAN_IFACE" up 2>/dev/null || return 1
    fi
    return 0
}

# The fingerprint of everything the cached VM files are built from.
vcan_inputs_hash() {
    {
        cat "$VCAN_VM_DIR/setup" "$VCAN_VM_DIR/init" "$VCAN_VM_DIR/lib.sh"
        printf '%s\n' "${VCAN_MODULES[@]}"
    } | sha256sum | cut -d' ' -f1
}

# True when setup has built the VM files from the current inputs.
vcan_vm_ready() {
    local stamp=$VCAN_CACHE/ready
    [[ -f $stamp && -f $VCAN_CACHE/vmlinux && -f $VCAN_CACHE/initramfs.cpio.gz ]] || return 1
    [[ $(sed -n 's/^inputs=//p' "$stamp") == "$(vcan_inputs_hash)" ]] || return 1
    command -v qemu-system-x86_64 >/dev/null 2>&1
}
