#!/usr/bin/env python3
"""Writes the seed corpus of the fuzz targets: tests/fuzz/corpus/<target>/, small valid
files of every format and variant the readers accept (each a few hundred bytes), from
which libFuzzer mutates. Run it again after changing a format; the files are committed."""
import math
import os
import shutil
import struct
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus")


def put(target, name, data):
    d = os.path.join(ROOT, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data.encode() if isinstance(data, str) else data)


def lzf(data):
    """A small LZF compressor (greedy, 3-byte matches): literal runs and back-references."""
    out, lit, i, table = bytearray(), bytearray(), 0, {}

    def flush():
        nonlocal lit
        while lit:
            chunk = lit[:32]
            out.append(len(chunk) - 1)
            out.extend(chunk)
            lit = lit[32:]

    while i < len(data):
        key = bytes(data[i:i + 3])
        ref = table.get(key)
        table[key] = i
        if ref is not None and len(key) == 3 and 0 < i - ref <= 8192:
            n = 3
            while i + n < len(data) and n < 264 and data[ref + n] == data[i + n]:
                n += 1
            flush()
            off, ln = i - ref - 1, n - 2
            if ln < 7:
                out.append((ln << 5) | (off >> 8))
            else:
                out.append((7 << 5) | (off >> 8))
                out.append(ln - 7)
            out.append(off & 0xFF)
            i += n
        else:
            lit.append(data[i])
            i += 1
    flush()
    return bytes(out)


PTS = [(1.0 + 0.5 * k, -2.0 + k, 0.25 * (k % 3)) for k in range(6)]


def pcd_header(fields, sizes, types, counts, n, data):
    return (f"# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {' '.join(fields)}\n"
            f"SIZE {' '.join(map(str, sizes))}\nTYPE {' '.join(types)}\nCOUNT {' '.join(map(str, counts))}\n"
            f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n")


def pcd():
    n = len(PTS)
    put("fuzz_pcd", "ascii.pcd", pcd_header("x y z".split(), [4] * 3, "FFF", [1] * 3, n, "ascii")
        + "".join(f"{x} {y} {z}\n" for x, y, z in PTS) )
    put("fuzz_pcd", "ascii_nan_rgb.pcd", pcd_header(["x", "y", "z", "rgb"], [4] * 4, "FFFU", [1] * 4, 2, "ascii")
        + "nan nan nan 0\n1 2 3 4278190080\n")
    body = b"".join(struct.pack("<ffff", x, y, z, 7.0) for x, y, z in PTS)
    put("fuzz_pcd", "binary.pcd", pcd_header(["x", "y", "z", "intensity"], [4] * 4, "FFFF", [1] * 4, n, "binary").encode() + body)
    body = b"".join(struct.pack("<dddBh", x, y, z, 1, -2) for x, y, z in PTS)
    put("fuzz_pcd", "binary_double.pcd", pcd_header(["x", "y", "z", "ring", "t"], [8, 8, 8, 1, 2], "FFFUI", [1] * 5, n, "binary").encode() + body)
    raw = b"".join(struct.pack("<" + "f" * n, *[p[a] for p in PTS]) for a in range(3)) + bytes(4 * n)
    packed = lzf(raw)
    put("fuzz_pcd", "compressed.pcd", pcd_header(["x", "y", "z", "_"], [4] * 4, "FFFU", [1] * 4, n, "binary_compressed").encode()
        + struct.pack("<II", len(packed), len(raw)) + packed)
    put("fuzz_pcd", "organised.pcd", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 2\nDATA ascii\n1 2 3\n4 5 6\nnan nan nan\n7 8 9\n")


def ply_header(fmt, elements):
    h = f"ply\nformat {fmt} 1.0\ncomment fuzz seed\n"
    for name, count, props in elements:
        h += f"element {name} {count}\n" + "".join(f"property {p}\n" for p in props)
    return h + "end_header\n"


def ply():
    n = len(PTS)
    xyz = ["float x", "float y", "float z"]
    put("fuzz_ply", "ascii.ply", ply_header("ascii", [("vertex", n, xyz + ["uchar red"])])
        + "".join(f"{x} {y} {z} 255\n" for x, y, z in PTS))
    put("fuzz_ply", "ascii_faces.ply", ply_header("ascii", [("vertex", 3, xyz), ("face", 1, ["list uchar int vertex_indices"])])
        + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    for fmt, e in (("binary_little_endian", "<"), ("binary_big_endian", ">")):
        body = b"".join(struct.pack(e + "fffB", x, y, z, 9) for x, y, z in PTS)
        put("fuzz_ply", fmt + ".ply", ply_header(fmt, [("vertex", n, xyz + ["uchar intensity"])]).encode() + body)
    body = struct.pack("<BiiBii", 2, 0, 1, 2, 1, 2) + b"".join(struct.pack("<ddd", x, y, z) for x, y, z in PTS)
    put("fuzz_ply", "lists_first.ply", ply_header("binary_little_endian", [("edge", 2, ["list uchar int v"]),
        ("vertex", n, ["double x", "double y", "double z"])]).encode() + body)


def bins():
    put("fuzz_scan_bin", "points.bin", b"".join(struct.pack("<ffff", x, y, z, 0.5) for x, y, z in PTS))
    put("fuzz_scan_bin", "nan.bin", struct.pack("<ffff", math.nan, 1, 2, 0) + struct.pack("<ffff", 1, 2, 3, 0))
    put("fuzz_scan_bin", "one.bin", struct.pack("<ffff", 1e5, 2, 3, 0) + struct.pack("<ffff", 1, 2, 3, 0))


def poses():
    put("fuzz_poses", "poses.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 2.5 0 1 0 -1 0 0 1 0.25\n"
        "0.99500417 -0.09983342 0 1 0.09983342 0.99500417 0 2 0 0 1 3\n")
    put("fuzz_poses", "times.txt", "0.0\n0.1\n0.2\n")
    put("fuzz_poses", "calib.txt", "P0: 7.2e2 0 6.0e2 0 0 7.2e2 1.8e2 0 0 0 1 0\n"
        "Tr: 4.27e-04 -9.99e-01 -8.08e-03 -1.19e-02 -7.21e-03 8.08e-03 -9.99e-01 -5.40e-02 9.99e-01 4.85e-04 -7.21e-03 -2.92e-01\n")
    put("fuzz_poses", "crlf.txt", "1 0 0 0 0 1 0 0 0 0 1 0\r\n\r\n1e3 0 0 0 0 1 0 0 0 0 1 0\r\n")


def sensor():
    put("fuzz_sensor_yaml", "sensor.yaml", "# written by frame simulate\nname: vlp16\nbeams: 16\nvfov_min_deg: -15\n"
        "vfov_max_deg: 15\nmax_range_m: 100\nhorizontal_resolution_deg: 0.2\nrange_noise_m: 0.02\n")
    put("fuzz_sensor_yaml", "flow.yaml", "{beams: 64, vfov_min_deg: -24.9, vfov_max_deg: 2.0, max_range_m: 120}\n")


if __name__ == "__main__":
    shutil.rmtree(ROOT, ignore_errors=True)
    for t in ["fuzz_pcd", "fuzz_ply", "fuzz_scan_bin", "fuzz_poses", "fuzz_sensor_yaml"]:
        os.makedirs(os.path.join(ROOT, t))
    pcd(); ply(); bins(); poses(); sensor()
    print("corpus:", sum(len(f) for _, _, f in os.walk(ROOT)), "files in", ROOT, file=sys.stderr)
