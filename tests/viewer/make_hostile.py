"""Rewrites a copy of a recording so that every string the replay page shows from it is
markup and script: the food's name (objects.jsonl), the algorithm (meta.json, in the title).
usage: python make_hostile.py RECORDING COPY"""
import json
import shutil
import sys

src, dst = sys.argv[1], sys.argv[2]
shutil.copytree(src, dst)
rows = [json.loads(line) for line in open(f"{dst}/objects.jsonl") if line.strip()]
for r in rows:
    r["food"] = "<img src=x onerror=\"document.title='PWNED'\">"
with open(f"{dst}/objects.jsonl", "w") as f:
    f.write("".join(json.dumps(r) + "\n" for r in rows))
meta = json.load(open(f"{dst}/meta.json"))
meta["algorithm"] = '<script>document.title="PWNED"</script><img src=x onerror="alert(1)">'
json.dump(meta, open(f"{dst}/meta.json", "w"))
