"""Registers and stack frame a thread of each kernel in CUDA CUBINs, read from the ELF's
``.nv.info`` attributes (EIATTR_REGCOUNT 0x2f, EIATTR_FRAME_SIZE 0x11, keyed by the kernel
symbol's index), so launch configurations can be reasoned about without a GPU:

    python examples/precompile_cuda.py --arch 90 --out .gpu/kcache
    python examples/kernel_registers.py ".gpu/kcache/*wavefront*/*.cubin" ".gpu/kcache/*ssr*/*.cubin"

Occupancy follows: at R registers (allocated in units of 8) an SM of 65536 holds
floor(65536 / (ceil(R / 8) 8 x block)) blocks of ``block`` threads.
"""

import glob
import struct
import sys


def kernel_resources(path: str) -> dict[str, tuple[int | None, int | None, int]]:
    """{kernel name: (registers, stack frame bytes, code bytes)} of one CUBIN."""
    with open(path, "rb") as f:
        b = f.read()
    shoff = struct.unpack_from("<Q", b, 0x28)[0]
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", b, 0x3A)
    secs = [struct.unpack_from("<IIQQQQIIQQ", b, shoff + i * shentsize) for i in range(shnum)]
    names = secs[shstrndx][4]

    def name(off):
        return b[names + off:b.index(b"\0", names + off)].decode()

    regs, frame, texts = {}, {}, {}
    for sec in secs:
        n = name(sec[0])
        if n.startswith(".text."):
            texts[n[6:]] = (sec[7] & 0xFFFFFF, sec[5])  # sh_info: symbol index; sh_size
        elif n == ".nv.info":
            p, end = sec[4], sec[4] + sec[5]
            while p < end:
                fmt, attr = b[p], b[p + 1]
                size = struct.unpack_from("<H", b, p + 2)[0] if fmt == 4 else 0
                if fmt == 4 and size == 8:
                    sym, val = struct.unpack_from("<II", b, p + 4)
                    if attr == 0x2F:
                        regs[sym] = val
                    elif attr == 0x11:
                        frame[sym] = val
                p += 4 + size
    return {k: (regs.get(sym), frame.get(sym), size) for k, (sym, size) in texts.items()}


def main(argv=None) -> int:
    patterns = sys.argv[1:] if argv is None else argv
    if not patterns:
        print(__doc__)
        return 2
    for pattern in patterns:
        for path in sorted(glob.glob(pattern)):
            for k, (r, fr, size) in kernel_resources(path).items():
                if k.endswith("_cuda_kernel_forward"):
                    print(f"{r!s:>4} regs  frame {fr!s:>5} B  code {size / 1024:6.1f} KiB  {k[:-len('_cuda_kernel_forward')]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
