#!/usr/bin/env python3
"""The runtime's C API from Python through ctypes (no build step): load a .nvdb or .tpatlas and
print the irradiance at points, with the exact bits of the C++ runtime.

    sample_volume.py LIBTPROBE_RT VOLUME X Y Z [NX NY NZ] [--decode D] [--hex]
    sample_volume.py LIBTPROBE_RT VOLUME --stdin [--hex]

LIBTPROBE_RT is the path of libtprobe_rt.so (the runtime package component installs it). With
--stdin, each input line "X Y Z NX NY NZ [DECODE]" gives one lookup and one output line. With
--hex the RGB floats are printed as their IEEE bit patterns, for exact comparisons."""
import ctypes
import struct
import sys


class Options(ctypes.Structure):
    """tprobe_rt_options (tprobe/runtime/tprobe_rt.h), field for field."""
    _fields_ = [("size", ctypes.c_uint32), ("decode", ctypes.c_int32), ("use_sh1", ctypes.c_int32),
                ("normal_bias", ctypes.c_float), ("backface_weight", ctypes.c_int32), ("backface_floor", ctypes.c_float),
                ("visibility", ctypes.c_int32), ("visibility_start", ctypes.c_float), ("visibility_end", ctypes.c_float)]


def load_library(path):
    lib = ctypes.CDLL(path)
    lib.tprobe_rt_abi_version.restype = ctypes.c_uint32
    lib.tprobe_rt_status_text.restype = ctypes.c_char_p
    lib.tprobe_rt_status_text.argtypes = [ctypes.c_int]
    lib.tprobe_rt_default_options.argtypes = [ctypes.POINTER(Options)]
    lib.tprobe_rt_load.restype = ctypes.c_int
    lib.tprobe_rt_load.argtypes = [ctypes.c_char_p, ctypes.POINTER(ctypes.c_void_p)]
    lib.tprobe_rt_free.argtypes = [ctypes.c_void_p]
    lib.tprobe_rt_probe_count.restype = ctypes.c_uint32
    lib.tprobe_rt_probe_count.argtypes = [ctypes.c_void_p]
    floats3 = ctypes.c_float * 3
    lib.tprobe_rt_sample.restype = ctypes.c_int
    lib.tprobe_rt_sample.argtypes = [ctypes.c_void_p, floats3, floats3, ctypes.POINTER(Options), floats3]
    if lib.tprobe_rt_abi_version() != 1:
        raise RuntimeError("libtprobe_rt ABI %d, this script speaks 1" % lib.tprobe_rt_abi_version())
    return lib


def sample(lib, vol, point, normal, decode, hexbits):
    floats3 = ctypes.c_float * 3
    p, n = floats3(*point), floats3(*normal)
    opt = Options()
    lib.tprobe_rt_default_options(ctypes.byref(opt))
    opt.decode = decode
    rgb = floats3()
    answered = lib.tprobe_rt_sample(vol, p, n, ctypes.byref(opt), rgb)
    if hexbits:
        return "%d %s" % (answered, " ".join("%08x" % struct.unpack("<I", struct.pack("<f", c))[0] for c in rgb))
    if answered:
        return "%u probes; irradiance %g %g %g W m^-2" % (lib.tprobe_rt_probe_count(vol), rgb[0], rgb[1], rgb[2])
    return "no valid probe around the point"


def main(argv):
    hexbits = "--hex" in argv
    from_stdin = "--stdin" in argv
    args = [a for a in argv if a not in ("--hex", "--stdin")]
    decode = -1
    if "--decode" in args:
        i = args.index("--decode")
        decode = int(args[i + 1])
        del args[i:i + 2]
    if len(args) not in ((2,) if from_stdin else (5, 8)):
        sys.stderr.write(__doc__)
        return 2
    lib = load_library(args[0])
    vol = ctypes.c_void_p()
    status = lib.tprobe_rt_load(args[1].encode(), ctypes.byref(vol))
    if status != 0:
        sys.stderr.write("sample_volume.py: %s: %s\n" % (args[1], lib.tprobe_rt_status_text(status).decode()))
        return 1
    if from_stdin:
        for line in sys.stdin:
            f = line.split()
            if not f:
                continue
            print(sample(lib, vol, [float(x) for x in f[0:3]], [float(x) for x in f[3:6]], int(f[6]) if len(f) > 6 else decode, hexbits))
    else:
        normal = [float(x) for x in args[5:8]] if len(args) == 8 else [0.0, 1.0, 0.0]
        print(sample(lib, vol, [float(x) for x in args[2:5]], normal, decode, hexbits))
    lib.tprobe_rt_free(vol)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
