#!/usr/bin/env python3
"""Independent check of `topomatch eval`: the mean Princeton error of a map by Dijkstra on
the target's edge graph (not fast marching), with vts ground truth, in plain Python.

    tools/check_eval.py SOURCE.off TARGET.off MAP.txt A.vts B.vts

Edge-graph Dijkstra overestimates geodesics by a few percent (zig-zag paths), so agreement
within ~15% with `topomatch eval` is what to expect, not equality."""
import heapq
import math
import sys


def read_off(path):
    with open(path) as f:
        tokens = [t for line in f for t in line.split('#')[0].split()]
    assert tokens[0] == 'OFF', path
    nv, nf = int(tokens[1]), int(tokens[2])
    pos = 4
    verts = []
    for _ in range(nv):
        verts.append(tuple(float(x) for x in tokens[pos:pos + 3]))
        pos += 3
    faces = []
    for _ in range(nf):
        k = int(tokens[pos])
        idx = [int(x) for x in tokens[pos + 1:pos + 1 + k]]
        pos += 1 + k
        for i in range(1, k - 1):
            faces.append((idx[0], idx[i], idx[i + 1]))
    return verts, faces


def main():
    src, tgt, mapfile, avts, bvts = sys.argv[1:6]
    verts, faces = read_off(tgt)
    adj = [dict() for _ in verts]
    area = 0.0
    for a, b, c in faces:
        pa, pb, pc = verts[a], verts[b], verts[c]
        u = [pb[i] - pa[i] for i in range(3)]
        v = [pc[i] - pa[i] for i in range(3)]
        cr = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
        area += 0.5 * math.sqrt(sum(x * x for x in cr))
        for x, y in ((a, b), (b, c), (c, a)):
            d = math.dist(verts[x], verts[y])
            adj[x][y] = d
            adj[y][x] = d
    mapping = {}
    for line in open(mapfile):
        if line.strip() and not line.lstrip().startswith('#'):
            s, t = line.split()
            mapping[int(s)] = int(t)
    A = [int(l) - 1 for l in open(avts) if l.strip()]
    B = [int(l) - 1 for l in open(bvts) if l.strip()]

    def dijkstra(s, t):
        dist = {s: 0.0}
        heap = [(0.0, s)]
        while heap:
            d, v = heapq.heappop(heap)
            if v == t:
                return d
            if d > dist.get(v, math.inf):
                continue
            for w, l in adj[v].items():
                nd = d + l
                if nd < dist.get(w, math.inf):
                    dist[w] = nd
                    heapq.heappush(heap, (nd, w))
        return math.inf

    errors = [dijkstra(mapping[a], b) for a, b in zip(A, B) if a in mapping]
    print('pairs %d, mean error %.5f of sqrt(area)' % (len(errors), sum(errors) / len(errors) / math.sqrt(area)))


if __name__ == '__main__':
    main()
