#!/usr/bin/env bash
# Offline check of the Kubernetes manifests (no cluster, no kubeconfig, no network but PyPI).
#
#   cluster/k8s/validate.sh [FILE.yaml ...]      (default: sweep-job.yaml merge-job.yaml)
#
# 1. Schema: the PyPI package kubernetes-validate (it ships the Kubernetes OpenAPI schemas of
#    1.25..1.37) checks every object in --strict mode (unknown fields are errors) against each
#    version in K8S_VERSIONS. `kubectl apply --dry-run=client` cannot do this offline: even with
#    --validate=false it asks the API server for discovery and fails with "connection refused".
# 2. Consistency of the sweep: completionMode Indexed, SHARD_COUNT == completions,
#    0 < parallelism <= completions, `--shard auto` in the command, the same OUT, image and PVC in
#    the sweep and the merge Job.
#
# Environment: K8S_VERSIONS (default "1.29.0 1.33.0 1.37.0"; backoffLimitPerIndex needs >= 1.29),
# KV_VENV (the virtualenv it creates once, default ~/.cache/sim-cluster/kv-venv).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
K8S_VERSIONS="${K8S_VERSIONS:-1.29.0 1.33.0 1.37.0}"
KV_VENV="${KV_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/sim-cluster/kv-venv}"
KV_PIN="kubernetes-validate==1.37.0"
if [ "$#" -gt 0 ]; then files=("$@"); else files=("$here/sweep-job.yaml" "$here/merge-job.yaml"); fi

fail() { echo "validate.sh: FAIL: $*" >&2; exit 1; }

if [ ! -x "$KV_VENV/bin/kubernetes-validate" ]; then
  python3 -m venv "$KV_VENV" >/dev/null || fail "python3 -m venv $KV_VENV failed (apt-get install python3-venv)"
  "$KV_VENV/bin/pip" install -q --disable-pip-version-check "$KV_PIN" >/dev/null \
    || fail "pip install $KV_PIN failed"
fi

for v in $K8S_VERSIONS; do
  "$KV_VENV/bin/kubernetes-validate" --strict --quiet -k "$v" "${files[@]}" \
    || fail "schema check against Kubernetes $v (see the ERROR lines above)"
done

"$KV_VENV/bin/python" - "${files[@]}" <<'PY' || fail "consistency check (see above)"
import sys, yaml
docs = [d for f in sys.argv[1:] for d in yaml.safe_load_all(open(f)) if d]
jobs = [d for d in docs if d.get("kind") == "Job"]
indexed = [j for j in jobs if j["spec"].get("completionMode") == "Indexed"]
errors = []
def env(c):
    return {e["name"]: e.get("value") for e in c.get("env", [])}
def pvcs(j):
    return {v["persistentVolumeClaim"]["claimName"] for v in j["spec"]["template"]["spec"].get("volumes", []) if "persistentVolumeClaim" in v}
if not indexed:
    errors.append("no Job with completionMode: Indexed")
for j in indexed:
    s, name = j["spec"], j["metadata"]["name"]
    n, m = s.get("completions"), s.get("parallelism", 1)
    c = s["template"]["spec"]["containers"][0]
    e = env(c)
    cmd = " ".join(c.get("command", []) + c.get("args", []))
    if not isinstance(n, int) or n < 1: errors.append(f"{name}: completions must be a positive integer")
    elif not (0 < m <= n): errors.append(f"{name}: parallelism {m} must be in 1..completions ({n})")
    if e.get("SHARD_COUNT") != str(n): errors.append(f"{name}: env SHARD_COUNT={e.get('SHARD_COUNT')!r} differs from completions={n}")
    if "--shard auto" not in cmd or "--shard-count" not in cmd: errors.append(f"{name}: command lacks --shard auto --shard-count")
    if "JOB_COMPLETION_INDEX" not in cmd: errors.append(f"{name}: output directory does not use JOB_COMPLETION_INDEX")
    if s["template"]["spec"].get("restartPolicy") != "Never": errors.append(f"{name}: restartPolicy should be Never")
    for other in jobs:
        if other is j: continue
        oc = other["spec"]["template"]["spec"]["containers"][0]
        on = other["metadata"]["name"]
        if env(oc).get("OUT") != e.get("OUT"): errors.append(f"{on}: OUT {env(oc).get('OUT')!r} differs from {name}'s {e.get('OUT')!r}")
        if oc.get("image") != c.get("image"): errors.append(f"{on}: image differs from {name}'s")
        if pvcs(other) != pvcs(j): errors.append(f"{on}: PVC differs from {name}'s")
claims = {d["metadata"]["name"] for d in docs if d.get("kind") == "PersistentVolumeClaim"}
for j in jobs:
    missing = pvcs(j) - claims
    if missing: errors.append(f"{j['metadata']['name']}: PVC {sorted(missing)} not defined in these files")
for e in errors: print("  " + e, file=sys.stderr)
sys.exit(1 if errors else 0)
PY

echo "validate.sh: OK: ${files[*]##*/} against Kubernetes $K8S_VERSIONS (strict schema + sweep consistency)"
