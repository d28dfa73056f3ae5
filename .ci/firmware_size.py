#!/usr/bin/env python3
"""Flash and RAM use of a firmware ELF, against a budget.

    python3 .ci/firmware_size.py IMAGE.elf FLASH_BUDGET_BYTES RAM_BUDGET_BYTES

Reads the ELF's section headers (32-bit little-endian ARM, the standard
library only). Flash is every allocated section with contents: code and
read-only data in flash, and the initial values of .data, which are stored
in flash and copied to RAM at boot. RAM is every allocated section that
lives at a RAM address: .data, .bss and .uninit. The stack is not counted:
flip-link gives it all the RAM the static data leaves. Prints one line per
region and exits 1 if either is over its budget.
"""

import struct
import sys

SHF_ALLOC = 0x2
SHT_NOBITS = 8
RAM_START, RAM_END = 0x2000_0000, 0x4000_0000
FLASH_START, FLASH_END = 0x0800_0000, 0x1000_0000


def sections(path):
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] != b"\x7fELF" or data[4] != 1 or data[5] != 1:
        sys.exit(f"{path}: not a 32-bit little-endian ELF")
    shoff, = struct.unpack_from("<I", data, 0x20)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x2E)
    headers = [struct.unpack_from("<IIIIIIIIII", data, shoff + i * shentsize) for i in range(shnum)]
    strtab_off = headers[shstrndx][4]
    for name_off, kind, flags, addr, _off, size, *_ in headers:
        end = data.index(b"\0", strtab_off + name_off)
        yield data[strtab_off + name_off:end].decode(), kind, flags, addr, size


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    path, flash_budget, ram_budget = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    flash, ram = {}, {}
    for name, kind, flags, addr, size in sections(path):
        if not flags & SHF_ALLOC or size == 0:
            continue
        in_ram = RAM_START <= addr < RAM_END
        if kind != SHT_NOBITS and (in_ram or FLASH_START <= addr < FLASH_END):
            flash[name] = size
        if in_ram:
            ram[name] = size
    ok = True
    for region, used, budget in (("flash", flash, flash_budget), ("RAM (static)", ram, ram_budget)):
        total = sum(used.values())
        parts = " + ".join(f"{name} {size}" for name, size in used.items())
        verdict = "ok" if total <= budget else "OVER BUDGET"
        print(f"{region}: {total} bytes ({total / 1024:.1f} KiB) of a {budget // 1024} KiB budget, "
              f"{100 * total / budget:.0f} %: {verdict} ({parts})")
        ok &= total <= budget
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
