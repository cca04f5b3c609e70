#!/usr/bin/env python3
# with_lightmap_uvs.py IN.gltf OUT.gltf FILL MARGIN: IN (a self-contained
# .gltf of non-indexed triangles, as relume-make-scene writes) with lightmap
# UVs (TEXCOORD_1) added: every triangle its own cell of a square grid, laid
# flat in its plane and scaled to FILL of the cell, MARGIN from its corner
# (both in cells). Two files of the same FILL and another MARGIN have the same
# atlas size and other UVs (tests/precompute/surface_test.sh).
import base64, json, math, struct, sys
src, dst, fill, margin = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
g = json.load(open(src))
buf = bytearray(base64.b64decode(g['buffers'][0]['uri'].split(',', 1)[1]))
prims = [p for m in g['meshes'] for p in m['primitives']]
def positions(p):
    a = g['accessors'][p['attributes']['POSITION']]
    v = g['bufferViews'][a['bufferView']]
    o = v.get('byteOffset', 0) + a.get('byteOffset', 0)
    return [struct.unpack_from('<3f', buf, o + 12 * i) for i in range(a['count'])]
tris = sum(len(positions(p)) // 3 for p in prims)
side = math.ceil(math.sqrt(tris))
t = 0
for p in prims:
    pos = positions(p)
    uv = []
    for k in range(0, len(pos), 3):
        a, b, c = pos[k:k + 3]
        e1 = [b[i] - a[i] for i in range(3)]; e2 = [c[i] - a[i] for i in range(3)]
        n = [e1[1]*e2[2]-e1[2]*e2[1], e1[2]*e2[0]-e1[0]*e2[2], e1[0]*e2[1]-e1[1]*e2[0]]
        l1 = math.sqrt(sum(x * x for x in e1)); u = [x / l1 for x in e1]
        ln = math.sqrt(sum(x * x for x in n)); n = [x / ln for x in n]
        w = [n[1]*u[2]-n[2]*u[1], n[2]*u[0]-n[0]*u[2], n[0]*u[1]-n[1]*u[0]]
        q = [(sum((v[i]-a[i])*u[i] for i in range(3)), sum((v[i]-a[i])*w[i] for i in range(3))) for v in (a, b, c)]
        lo = [min(x[j] for x in q) for j in (0, 1)]; span = max(max(x[j] for x in q) - lo[j] for j in (0, 1))
        cx, cy = t % side, t // side
        for x in q:
            uv += [(cx + margin + fill * (x[0] - lo[0]) / span) / side, (cy + margin + fill * (x[1] - lo[1]) / span) / side]
        t += 1
    while len(buf) % 4: buf.append(0)
    off = len(buf); buf += struct.pack('<%df' % len(uv), *uv)
    g['bufferViews'].append({'buffer': 0, 'byteOffset': off, 'byteLength': 4 * len(uv)})
    g['accessors'].append({'bufferView': len(g['bufferViews']) - 1, 'componentType': 5126, 'count': len(uv) // 2, 'type': 'VEC2'})
    p['attributes']['TEXCOORD_1'] = len(g['accessors']) - 1
g['buffers'][0]['byteLength'] = len(buf)
g['buffers'][0]['uri'] = 'data:application/octet-stream;base64,' + base64.b64encode(bytes(buf)).decode()
json.dump(g, open(dst, 'w'))
