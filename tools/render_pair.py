#!/usr/bin/env python3
"""Pictures of a map: the target coloured by position, the source by the colour of each vertex's
image, rendered side by side (one tile per view and shape) into one PNG.

  tools/render_pair.py SOURCE TARGET MAP.txt OUT.png [--views diagonal,front] [--up auto|x|y|z] [--size 320]
  tools/render_pair.py --recompress FILE.png    (render_mesh's PNGs are stored uncompressed)

SOURCE/TARGET: OFF, OBJ or PLY (ASCII or binary) meshes, read here for the positions and by
build/render_mesh for the pictures (views: diagonal, front, back, left, right, top; --up as in
render_mesh). STL is refused: its vertices are merged by the reader, so read positions here
would not line up with the map's indices.
"""
import argparse, os, struct, subprocess, sys, tempfile, zlib

HERE = os.path.dirname(os.path.abspath(__file__))
RENDER = os.environ.get("RENDER_MESH", os.path.join(HERE, "..", "build", "render_mesh"))
PLY_TYPES = {"char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h",
             "ushort": "H", "uint16": "H", "int": "i", "int32": "i", "uint": "I", "uint32": "I",
             "float": "f", "float32": "f", "double": "d", "float64": "d"}


def read_ply_positions(path):
    with open(path, "rb") as f:
        data = f.read()
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        sys.exit(f"render_pair.py: {path}: not a PLY file")
    body = data.index(b"\n", end) + 1
    fmt, elements = "ascii", []
    for line in data[:end].decode("ascii", "replace").splitlines():
        w = line.split()
        if not w:
            continue
        if w[0] == "format":
            fmt = w[1]
        elif w[0] == "element":
            elements.append((w[1], int(w[2]), []))
        elif w[0] == "property":
            elements[-1][2].append(w[1:])
    for name, count, props in elements:  # positions are in the vertex element, read up to it
        names = [p[-1] for p in props]
        if name == "vertex":
            ix = [names.index(a) for a in "xyz"]
            break
    else:
        sys.exit(f"render_pair.py: {path}: PLY has no vertex element")
    if fmt == "ascii":
        tokens = data[body:].split()
        pos, pts = 0, []
        for name, count, props in elements:
            for _ in range(count):
                row = []
                for p in props:
                    if p[0] == "list":
                        n = int(float(tokens[pos])); row.append(None); pos += 1 + n
                    else:
                        row.append(float(tokens[pos])); pos += 1
                if name == "vertex":
                    pts.append(tuple(row[i] for i in ix))
            if name == "vertex":
                return pts
    order = "<" if fmt == "binary_little_endian" else ">"
    pos, pts = body, []
    for name, count, props in elements:
        if any(p[0] == "list" for p in props) and name != "vertex":
            sys.exit(f"render_pair.py: {path}: a list element comes before the vertices")
        row_fmt = order + "".join(PLY_TYPES[p[0]] for p in props)
        size = struct.calcsize(row_fmt)
        for k in range(count):
            row = struct.unpack_from(row_fmt, data, pos + k * size)
            if name == "vertex":
                pts.append(tuple(float(row[i]) for i in ix))
        pos += count * size
        if name == "vertex":
            return pts
    return pts


def read_positions(path):
    ext = os.path.splitext(path)[1].lower()
    if ext == ".ply":
        return read_ply_positions(path)
    if ext not in (".off", ".obj"):
        sys.exit(f"render_pair.py: {path}: positions are read from OFF, OBJ or PLY only")
    pts = []
    with open(path) as f:
        if ext == ".off":
            lines = [l.split("#")[0].strip() for l in f]
            lines = [l for l in lines if l]
            head = lines[0]
            rest = lines[1:]
            if head != "OFF":  # counts on the OFF line
                rest = [head[3:].strip()] + rest
            n = int(rest[0].split()[0])
            for l in rest[1:1 + n]:
                x, y, z = map(float, l.split()[:3])
                pts.append((x, y, z))
        else:
            for l in f:
                if l.startswith("v "):
                    pts.append(tuple(map(float, l.split()[1:4])))
    return pts


def position_colors(pts):
    lo = [min(p[k] for p in pts) for k in range(3)]
    hi = [max(p[k] for p in pts) for k in range(3)]
    out = []
    for p in pts:
        out.append(tuple(int(round(40 + 215 * min(max((p[k] - lo[k]) / max(hi[k] - lo[k], 1e-300), 0), 1)))
                         for k in range(3)))
    return out


def read_map(path, n):
    m = [-1] * n
    with open(path) as f:
        for l in f:
            if l.startswith("#") or not l.strip():
                continue
            s, t = l.split()[:2]
            m[int(s)] = int(t)
    return m


def read_ppm(path):
    with open(path, "rb") as f:
        data = f.read()
    parts = data.split(b"\n", 3)
    w, h = map(int, parts[1].split())
    return w, h, parts[3]


def write_png(path, w, h, rgb):
    raw = b"".join(b"\x00" + rgb[y * w * 3:(y + 1) * w * 3] for y in range(h))
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xffffffff)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    with open(path + ".tmp", "wb") as f:
        f.write(png)
    os.replace(path + ".tmp", path)


def recompress(path):
    data = open(path, "rb").read()
    pos, idat, w, h = 8, b"", 0, 0
    while pos < len(data):
        n = struct.unpack(">I", data[pos:pos + 4])[0]
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h = struct.unpack(">II", body[:8])
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    rgb = b"".join(raw[y * (3 * w + 1) + 1:(y + 1) * (3 * w + 1)] for y in range(h))
    write_png(path, w, h, rgb)


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--recompress":
        return recompress(sys.argv[2])
    ap = argparse.ArgumentParser()
    ap.add_argument("source"); ap.add_argument("target"); ap.add_argument("map"); ap.add_argument("out")
    ap.add_argument("--views", default="diagonal,front"); ap.add_argument("--size", type=int, default=320)
    ap.add_argument("--up", default="auto", choices=["auto", "x", "y", "z"])
    a = ap.parse_args()
    for v in a.views.split(","):
        if v not in ("diagonal", "front", "back", "left", "right", "top"):
            ap.error(f"--views: {v} is not one of diagonal, front, back, left, right, top")
    ps, pt = read_positions(a.source), read_positions(a.target)
    ct = position_colors(pt)
    m = read_map(a.map, len(ps))
    cs = [ct[t] if 0 <= t < len(ct) else (128, 128, 128) for t in m]
    tiles = []
    with tempfile.TemporaryDirectory() as tmp:
        for mesh, cols, name in ((a.source, cs, "s"), (a.target, ct, "t")):
            cf = os.path.join(tmp, name + ".txt")
            with open(cf, "w") as f:
                f.write("".join(f"{r} {g} {b}\n" for r, g, b in cols))
            for v in a.views.split(","):
                out = os.path.join(tmp, f"{name}-{v}.ppm")
                subprocess.run([RENDER, mesh, out, "--view", v, "--up", a.up, "--size", str(a.size), "--colors", cf],
                               check=True)
                tiles.append(read_ppm(out))
    w = sum(t[0] for t in tiles); h = max(t[1] for t in tiles)
    rows = []
    for y in range(h):
        rows.append(b"".join(t[2][y * t[0] * 3:(y + 1) * t[0] * 3] for t in tiles))
    write_png(a.out, w, h, b"".join(rows))


if __name__ == "__main__":
    main()
