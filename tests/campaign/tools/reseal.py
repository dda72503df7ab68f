#!/usr/bin/env python3
"""reseal.py FILE [python-expr-on-d ...]: applies edits to a host-sim partial (d is the dict) and reseals its digest (FNV-1a 64 of compact JSON with digest empty)."""
import json, sys
def fnv(b):
    h = 0xcbf29ce484222325
    for x in b:
        h = ((h ^ x) * 0x100000001b3) & 0xffffffffffffffff
    return h
def ser(v):
    if isinstance(v, bool): return 'true' if v else 'false'
    if v is None: return 'null'
    if isinstance(v, int): return str(v)
    if isinstance(v, float):
        if v != v or v in (float('inf'), float('-inf')): return 'null'
        r = repr(v)
        if 'e' in r:
            m, e = r.split('e'); e = int(e)
            return m + 'e' + ('+' if e > 0 else '-') + str(abs(e))
        return r
    if isinstance(v, str): return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list): return '[' + ','.join(ser(x) for x in v) + ']'
    return '{' + ','.join(json.dumps(k, ensure_ascii=False) + ':' + ser(x) for k, x in v.items()) + '}'
f = sys.argv[1]
d = json.load(open(f))
for e in sys.argv[2:]:
    exec(e)
d['digest'] = ''
d['digest'] = '%016x' % fnv(ser(d).encode())
open(f, 'w').write(json.dumps(d, indent=2))
