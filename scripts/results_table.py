#!/usr/bin/env python3
"""Markdown tables from the JSON reports scripts/measure.sh writes: one row per scene and variant."""
import glob, json, os, sys

def main(d):
    rows = []
    for f in sorted(glob.glob(os.path.join(d, "*-plain.json")) + glob.glob(os.path.join(d, "*-subgroup.json"))):
        try:
            j = json.load(open(f))
        except json.JSONDecodeError:
            continue
        rows.append(j)
    if not rows:
        sys.exit(f"no reports in {d}")
    print(f"Device: {rows[0]['device']} ({rows[0]['driver'].strip()}); median of {rows[0]['runs']} runs after one warm-up.\n")
    stages = [s["stage"] for s in rows[0]["build_stages"]]
    print("| scene | tris | grid | refs | refs/tri | memory MiB | " + " | ".join(stages) + " | build ms |")
    print("|---|---|---|---|---|---|" + "---|" * len(stages) + "---|")
    seen = set()
    for j in rows:
        if j["scene"] in seen:
            continue
        seen.add(j["scene"])
        st = " | ".join(f"{s['median_ms']:.4f}" for s in j["build_stages"])
        g = "x".join(str(x) for x in j["grid_resolution"])
        print(f"| {j['scene']} | {j['triangles']} | {g} | {j['references']} | {j['references_per_triangle']:.2f} | "
              f"{j['structure_bytes'] / 1048576:.2f} | {st} | {j['build_gpu_ms']:.4f} |")
    print("\n| scene | variant | traversal ms | Mrays/s | hits | checked rays | false misses | false hits | wrong ids | t rel err median / p99 / max |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for j in sorted(rows, key=lambda j: (j["scene"], j["trace"]["mode"])):
        t = j["trace"]; a = t["accuracy"]
        print(f"| {j['scene']} | {t['mode'].lower()} {t['workgroup'][0]}x{t['workgroup'][1]} | {t['gpu_ms']:.4f} | {t['mrays_per_s']:.1f} | {t['hits']} | "
              f"{a['rays']} | {a['false_misses']} | {a['false_hits']} | {a['wrong_ids']} | "
              f"{a['t_rel_err_median']:.1e} / {a['t_rel_err_p99']:.1e} / {a['t_rel_err_max']:.1e} |")

if __name__ == "__main__":
    main(sys.argv[1])
