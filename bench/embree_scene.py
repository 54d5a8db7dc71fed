#!/usr/bin/env python3
"""Writes a tprobe scene (JSON) as input for Embree's `pathtracer` tutorial (embree-tools).

  python3 bench/embree_scene.py SCENE.json OUT_DIR [--mitsuba-sensor SCENE.xml]

Writes OUT_DIR/scene.obj (every object merged, transforms applied, triangles), OUT_DIR/scene.mtl
(one diffuse material per tprobe material: Kd = the albedo, Ks = 0, d = 1) and
OUT_DIR/pathtracer.args: the pathtracer's camera and light options on one line (OUT_DIR/camera.args:
the camera alone).

The tutorial (Embree 3.13.5) knows point, directional, distant and ambient lights only, and reads
no emission from OBJ materials, so:
  - each emissive polygon becomes a point light at its centroid (2% of the scene's size in front
    of it), intensity = emission x area (its on-axis intensity); the polygon stays in the OBJ as a
    diffuse surface;
  - an environment (constant or map) becomes an ambient light of radiance 1 (the pathtracer's
    ambient light: NEE by a cosine-distributed shadow ray, plus the radiance where a path escapes).
Textured materials get Kd = 0.5 x their albedo factor (the Debian build of the tutorial reads no
JPEG/PNG; the texels' mean is not computed here). The camera is the scene's first camera, or the
sensor of a Mitsuba scene file (--mitsuba-sensor; its fov is taken as the vertical one, so use a
square image). The output is built from data that is not ours to ship: write it to a temporary or
build folder, never into the repository.
"""
import json
import math
import os
import sys
import xml.etree.ElementTree as ET


def xform(m, p):
    if m is None:
        return tuple(p)
    return (m[0] * p[0] + m[1] * p[1] + m[2] * p[2] + m[3],
            m[4] * p[0] + m[5] * p[1] + m[6] * p[2] + m[7],
            m[8] * p[0] + m[9] * p[1] + m[10] * p[2] + m[11])


def det3(m):
    return (m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8])
            + m[2] * (m[4] * m[9] - m[5] * m[8]))


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def read_obj(path):
    """Positions and triangle fans of an OBJ file's faces (positions only)."""
    verts, tris = [], []
    with open(path, errors="replace") as f:
        for line in f:
            t = line.split()
            if not t:
                continue
            if t[0] == "v":
                verts.append((float(t[1]), float(t[2]), float(t[3])))
            elif t[0] == "f":
                idx = []
                for w in t[1:]:
                    i = int(w.split("/")[0])
                    idx.append(i - 1 if i > 0 else len(verts) + i)
                for k in range(1, len(idx) - 1):
                    tris.append((idx[0], idx[k], idx[k + 1]))
    return verts, tris


def transform_of(o):
    t = o.get("transform")
    if t is None:
        return None
    if set(t) != {"matrix"}:
        sys.exit("embree_scene.py: only 'matrix' transforms are supported (object %s)" % o.get("name"))
    return [float(x) for x in t["matrix"]]


def main():
    args = sys.argv[1:]
    sensor = None
    if "--mitsuba-sensor" in args:
        i = args.index("--mitsuba-sensor")
        sensor = args[i + 1]
        del args[i:i + 2]
    if len(args) != 2:
        sys.exit(__doc__)
    src, out = args
    base = os.path.dirname(os.path.abspath(src))
    scene = json.load(open(src))
    os.makedirs(out, exist_ok=True)
    mats = scene.get("materials", {})
    # triangles per material, emissive polygons
    groups = {}
    verts = []
    lights = []
    lo, hi = [1e30] * 3, [-1e30] * 3

    def add_tri(mat, a, b, c):
        n = len(verts)
        verts.extend((a, b, c))
        groups.setdefault(mat, []).append((n, n + 1, n + 2))
        for p in (a, b, c):
            for k in range(3):
                lo[k], hi[k] = min(lo[k], p[k]), max(hi[k], p[k])

    for o in scene["objects"]:
        m = transform_of(o)
        flip = m is not None and det3(m) < 0
        mat = o.get("material", "default")
        kind = o["type"]
        if kind == "polygon":
            pts = [xform(m, p) for p in o["vertices"]]
        elif kind == "quad":
            c, u, v = o["corner"], o["u"], o["v"]
            pts = [xform(m, p) for p in (c, [c[i] + u[i] for i in range(3)],
                                         [c[i] + u[i] + v[i] for i in range(3)], [c[i] + v[i] for i in range(3)])]
        elif kind == "obj":
            path = o["file"] if os.path.isabs(o["file"]) else os.path.join(base, o["file"])
            vs, ts = read_obj(path)
            vs = [xform(m, p) for p in vs]
            for t in ts:
                a, b, c = vs[t[0]], vs[t[1]], vs[t[2]]
                add_tri(mat, a, c, b) if flip else add_tri(mat, a, b, c)
            continue
        else:
            sys.exit("embree_scene.py: object type '%s' is not supported" % kind)
        for k in range(1, len(pts) - 1):
            add_tri(mat, pts[0], pts[k], pts[k + 1])
        em = mats.get(mat, {}).get("emission")
        if em and max(em) > 0:
            area, nrm, cen = 0.0, (0.0, 0.0, 0.0), [0.0, 0.0, 0.0]
            for k in range(1, len(pts) - 1):
                cr = cross(sub(pts[k], pts[0]), sub(pts[k + 1], pts[0]))
                area += 0.5 * norm(cr)
                nrm = tuple(nrm[i] + cr[i] for i in range(3))
            for p in pts:
                for i in range(3):
                    cen[i] += p[i] / len(pts)
            ln = norm(nrm)
            lights.append((cen, tuple(x / ln for x in nrm), [e * area for e in em]))

    size = max(hi[i] - lo[i] for i in range(3))
    with open(os.path.join(out, "scene.mtl"), "w") as f:
        for name in groups:
            md = mats.get(name, {})
            alb = md.get("albedo", 0.8)
            if not isinstance(alb, list):
                alb = [float(alb)] * 3
            if "albedo_texture" in md:
                alb = [0.5 * a for a in alb]
            f.write("newmtl %s\nKd %.6g %.6g %.6g\nKs 0 0 0\nNs 1\nd 1\n\n" % (name, alb[0], alb[1], alb[2]))
    with open(os.path.join(out, "scene.obj"), "w") as f:
        f.write("mtllib scene.mtl\n")
        for p in verts:
            f.write("v %.7g %.7g %.7g\n" % p)
        for name, ts in groups.items():
            f.write("g %s\nusemtl %s\n" % (name, name))
            for t in ts:
                f.write("f %d %d %d\n" % (t[0] + 1, t[1] + 1, t[2] + 1))

    opts = []
    if sensor:
        root = ET.parse(sensor).getroot()
        s = root.find("sensor")
        mv = [float(x) for x in s.find("transform/matrix").get("value").split()]
        fov = [float(x.get("value")) for x in s.findall("float") if x.get("name") == "fov"][0]
        pos, fwd, up = (mv[3], mv[7], mv[11]), (mv[2], mv[6], mv[10]), (mv[1], mv[5], mv[9])
        at = tuple(pos[i] + fwd[i] for i in range(3))
    else:
        cam = list(scene.get("cameras", {}).values())
        if not cam:
            sys.exit("embree_scene.py: the scene has no camera; give --mitsuba-sensor")
        pos, at, fov = cam[0]["from"], cam[0]["at"], cam[0].get("fov_deg", 60)
        up = cam[0].get("up", [0, 1, 0])
    opts += ["--vp"] + ["%.7g" % x for x in pos] + ["--vi"] + ["%.7g" % x for x in at]
    opts += ["--vu"] + ["%.7g" % x for x in up] + ["--fov", "%.7g" % fov]
    for cen, n, inten in lights:
        p = [cen[i] + 0.02 * size * n[i] for i in range(3)]
        opts += ["--pointlight"] + ["%.7g" % x for x in p] + ["%.7g" % x for x in inten]
    if "environment" in scene:
        opts += ["--ambientlight", "1", "1", "1"]
    with open(os.path.join(out, "pathtracer.args"), "w") as f:
        f.write(" ".join(opts) + "\n")
    with open(os.path.join(out, "camera.args"), "w") as f:  # the same without the lights
        f.write(" ".join(opts[:opts.index("--fov") + 2]) + "\n")
    ntri = sum(len(t) for t in groups.values())
    print("%s: %d triangles, %d materials, %d point lights%s -> %s" % (
        src, ntri, len(groups), len(lights), ", ambient light" if "environment" in scene else "", out))


if __name__ == "__main__":
    main()
