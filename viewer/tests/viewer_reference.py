"""An independent first hit for the probe tests: the course's conventions written again in
plain Python (viewing ray, quadratic for spheres, plane equation, Moller-Trumbore for
triangles), with no code shared with the library."""

import json
import math
import pathlib
import struct


def sub(a, b):
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def normalize(a):
    n = math.sqrt(dot(a, a))
    return [a[0] / n, a[1] / n, a[2] / n]


def read_stl_triangles(path):
    data = pathlib.Path(path).read_bytes()
    count = struct.unpack_from("<I", data, 80)[0]
    triangles = []
    for k in range(count):
        values = struct.unpack_from("<12f", data, 84 + 50 * k)
        triangles.append([list(values[3:6]), list(values[6:9]), list(values[9:12])])
    return triangles


def load(scene_path):
    scene = json.loads(pathlib.Path(scene_path).read_text())
    objects = []
    for item in scene["objects"]:
        if item["type"] == "soup":
            objects.append(("soup", read_stl_triangles(pathlib.Path(scene_path).parent / item["stl"])))
        else:
            objects.append((item["type"], item))
    return scene["camera"], objects


def viewing_ray(camera, row, col, width, height):
    w = [-x for x in normalize(camera["look"])]
    up = camera["up"]
    v = normalize(sub(up, [dot(up, w) * x for x in w]))
    u = cross(v, w)
    us = -camera["width"] / 2 + camera["width"] / width * (col + 0.5)
    vs = camera["height"] / 2 - camera["height"] / height * (row + 0.5)
    direction = [-camera["focal_length"] * w[k] + us * u[k] + vs * v[k] for k in range(3)]
    return camera["eye"], direction


def hit_triangle(origin, direction, a, b, c):
    """(t, u, v) of the ray's hit on triangle abc, or None (Moller-Trumbore)."""
    e1, e2 = sub(b, a), sub(c, a)
    p = cross(direction, e2)
    det = dot(e1, p)
    if det == 0:
        return None
    s = sub(origin, a)
    u = dot(s, p) / det
    q = cross(s, e1)
    v = dot(direction, q) / det
    if u < 0 or v < 0 or u + v > 1:
        return None
    return dot(e2, q) / det, u, v


def first_hit(scene_path, row, col, width, height, min_t=1.0):
    """{'object', 'type', 'triangle', 't', 'margin'}: the nearest hit with t >= min_t, margin being
    how far the hit is from a triangle edge in barycentrics (inf for spheres and planes)."""
    camera, objects = load(scene_path)
    origin, direction = viewing_ray(camera, row, col, width, height)
    best = None
    for index, (kind, item) in enumerate(objects):
        candidates = []
        if kind == "sphere":
            oc = sub(origin, item["center"])
            a, b, c = dot(direction, direction), 2 * dot(direction, oc), dot(oc, oc) - item["radius"] ** 2
            disc = b * b - 4 * a * c
            if disc >= 0:
                for t in sorted([(-b - math.sqrt(disc)) / (2 * a), (-b + math.sqrt(disc)) / (2 * a)]):
                    if t >= min_t:
                        candidates.append((t, -1, math.inf))
                        break
        elif kind == "plane":
            denominator = dot(direction, item["normal"])
            if denominator != 0:
                t = dot(sub(item["point"], origin), item["normal"]) / denominator
                if t >= min_t:
                    candidates.append((t, -1, math.inf))
        elif kind == "triangle":
            found = hit_triangle(origin, direction, *item["corners"])
            if found and found[0] >= min_t:
                candidates.append((found[0], -1, min(found[1], found[2], 1 - found[1] - found[2])))
        else:
            for k, (a, b, c) in enumerate(item):
                found = hit_triangle(origin, direction, a, b, c)
                if found and found[0] >= min_t:
                    candidates.append((found[0], k, min(found[1], found[2], 1 - found[1] - found[2])))
        for t, triangle, margin in candidates:
            if best is None or t < best["t"]:
                best = {"object": index, "type": kind, "triangle": triangle, "t": t, "margin": margin}
    return best
