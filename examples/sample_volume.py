#!/usr/bin/env python3
"""The runtime's C API from Python through ctypes (no build step): load a .nvdb or .tpatlas and
print the irradiance at points, with the exact bits of the C++ runtime.

    sample_volume.py LIBTPROBE_RT VOLUME X Y Z [NX NY NZ] [--decode D] [--hex]

LIBTPROBE_RT is the path of libtprobe_rt.so (the runtime package component installs it). With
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


def main(argv):
    hexbits = "--hex" in argv
    args = [a for a in argv if a != "--hex"]
    decode = -1
    if "--decode" in args:
        i = args.index("--decode")
        decode = int(args[i + 1])
        del args[i:i + 2]
    if len(args) not in (5, 8):
        sys.stderr.write(__doc__)
        return 2
    lib = load_library(args[0])
    vol = ctypes.c_void_p()
    status = lib.tprobe_rt_load(args[1].encode(), ctypes.byref(vol))
    if status != 0:
        sys.stderr.write("sample_volume.py: %s: %s\n" % (args[1], lib.tprobe_rt_status_text(status).decode()))
        return 1
    floats3 = ctypes.c_float * 3
    p = floats3(*[float(x) for x in args[2:5]])
    n = floats3(*([float(x) for x in args[5:8]] if len(args) == 8 else [0.0, 1.0, 0.0]))
    opt = Options()
    lib.tprobe_rt_default_options(ctypes.byref(opt))
    opt.decode = decode
    rgb = floats3()
    answered = lib.tprobe_rt_sample(vol, p, n, ctypes.byref(opt), rgb)
    if hexbits:
        print("%d %s" % (answered, " ".join("%08x" % struct.unpack("<I", struct.pack("<f", c))[0] for c in rgb)))
    elif answered:
        print("%u probes; irradiance %g %g %g W m^-2" % (lib.tprobe_rt_probe_count(vol), rgb[0], rgb[1], rgb[2]))
    else:
        print("no valid probe around the point")
    lib.tprobe_rt_free(vol)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
