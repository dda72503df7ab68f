import csv, sys, collections
ISSUE = {
 "run --json own FIFO: reader gets the report", "run --json own char device (c 1 3)",
 "run --json own /dev/full twin (c 1 7): error, node kept", "run --json /dev/null (the issue's node) stays a device",
 "run --json symlink to a folder: refused, folder kept",
 "check --json = spec's policy: refused, policy kept", "check --markdown = spec's mask: refused, mask kept",
 "golden = the spec itself + --update-golden: refused", "golden = the policy + --update-golden: refused",
 "golden absolute: refused", "import --out = the spec's weights: refused, weights kept",
 "import: weights x.manifest.json, --out x.img: refused",
 "merge: partial args (policy v.img) edited to --json v.img, resealed: refused, policy kept",
 "merge: threads u64::MAX in both partials (resealed): refused, no panic",
 "merge: edited reward, digest not updated: refused", "merge: reward 1e308 (resealed): out of range",
 "merge: reward \"inf\" string (resealed): refused", "merge: falls -1 (resealed): refused",
 "merge: edited trace digest, resealed (documented: cannot be recomputed)",
 "plan --resume: shards 4294967295: refused, no abort", "plan --resume: shards 3000000: refused", "plan --resume: shards 0: refused",
 "URDF chain of 4000 fixed joints: refused, no stack abort", "URDF chain of 100000 links (7 MB): refused within 10 s",
 "URDF chain of 975 fixed links (under the bound): loads in < 5 s", "URDF 975 fixed links on the base (wide): < 5 s",
 "a fresh old-style temp of a live PID is not deleted", "a fresh temp of another machine is not deleted",
 "train-victim on a locked --out: refused at once, names the holder", "two train-victim on one --out at once: the second refused",
 "check: spec with no assertions: refused", "check: fault window after the episode end: refused", "check: steps on fgsm: refused",
 "check: nonexistent mask on a spec without STAR: refused", "link Begin eps NaN: Nak", "link Begin eps -1: Nak",
 "link Begin eps inf normalised: Nak", "link Begin eps 3e38 raw: Nak", "plan --threads 0: refused", "plan --threads 100000: refused",
 "plan --k8s --jobs 0: refused", "plan: planned --json = --policy: refused", "run --policy FIFO: refused, no hang",
 "run --policy /dev/zero: refused, memory bounded",
 "v1 image with a bad CRC: names the CRC", "v1 image with a NaN weight (CRC fixed): names the value", "mask image as --policy: names the kind",
 "pil --native --attack critic: refused before starting", "check --compare missing file: names it, no update-golden hint",
 "merge of a check with a bad input: rc 2", "import --out .: names the folder, not 'the same file'",
 "serve: a cut frame does not hold back the next good frame",
}
rows = list(csv.reader(open(sys.argv[1]), delimiter="\t", quoting=csv.QUOTE_NONE))
t = collections.defaultdict(lambda: [0, 0, 0, 0])
seen = set()
for r in rows:
    res, cls, name = r[0], r[1], r[2]
    own = name in ISSUE; seen.add(name) if own else None
    i = 0 if own else 2
    t[cls][i] += 1; t[cls][i + 1] += res == "PASS"
print("| class | issue's cases (held/tried) | new cases (held/tried) | all (held/tried) |")
print("|---|---|---|---|")
T = [0, 0, 0, 0]
for c in sorted(t):
    a = t[c]; T = [x + y for x, y in zip(T, a)]
    print(f"| {c} | {a[1]}/{a[0]} | {a[3]}/{a[2]} | {a[1]+a[3]}/{a[0]+a[2]} |")
print(f"| **total** | {T[1]}/{T[0]} | {T[3]}/{T[2]} | {T[1]+T[3]}/{T[0]+T[2]} |")
missing = ISSUE - seen
if missing: print("NOT FOUND:", missing, file=sys.stderr)
