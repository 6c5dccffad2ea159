# Sharded `sim sweep` as a Kubernetes Indexed Job, and the PVC it writes to (merge: merge-job.yaml).
#
# What to change (keep the three "N" in step):
#   completions: N          number of shards (pods) in the study
#   parallelism: M          how many shards run at the same time (the throttle)
#   SHARD_COUNT: "N"        passed as --shard-count, must equal `completions`
#   SWEEP_ARGS              the sweep definition (amplitudes, seeds, variants, steps, config, set)
#   OUT                     study directory on the shared volume (one per study)
#   image                   the image of cluster/Containerfile (Debian 12, the packages of
#                           cluster/runtime-packages.txt, /usr/local/bin/sim; see cluster/README.md)
#   storageClassName / size of the PVC: a ReadWriteMany class of your cluster (NFS, CephFS, ...),
#                           since all shard pods mount it at once
#
# Run:    kubectl apply -f sweep-job.yaml           (the PVC and the sweep Job)
#         kubectl wait --for=condition=complete --timeout=24h job/sim-sweep
#         kubectl apply -f merge-job.yaml           (the merge, once every shard is done)
# Check it offline: cluster/k8s/validate.sh
#
# Each pod gets JOB_COMPLETION_INDEX (0..N-1) from the Job controller; `sim sweep --shard auto
# --shard-count N` runs that slice and writes $OUT/shard-$JOB_COMPLETION_INDEX/ (sweep.json,
# runs.csv, nodes.csv; runs.partial.csv holds the finished runs while it runs).
# A failed index is retried (backoffLimitPerIndex) with --resume, which skips the runs it
# already wrote.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: sim-sweep-data
  labels:
    app: sim-sweep
    part: sweep
spec:
  accessModes: ["ReadWriteMany"]
  # storageClassName: nfs-client
  resources:
    requests:
      storage: 5Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: sim-sweep
  labels:
    app: sim-sweep
    part: sweep
spec:
  completionMode: Indexed
  completions: 4          # N: number of shards
  parallelism: 2          # M: shards running at once
  backoffLimitPerIndex: 2 # retries of one failed shard (Kubernetes >= 1.29; else use backoffLimit)
  maxFailedIndexes: 0     # any shard that fails for good fails the Job (and the merge is not run)
  ttlSecondsAfterFinished: 604800
  template:
    metadata:
      labels:
        app: sim-sweep
        part: sweep
    spec:
      restartPolicy: Never
      containers:
        - name: sweep
          image: registry.example.org/lab/sim:latest   # CHANGE: the image of cluster/Containerfile
          imagePullPolicy: IfNotPresent
          env:
            - name: OUT
              value: /data/study-001                  # CHANGE: one directory per study
            - name: SHARD_COUNT
              value: "4"                              # N: must equal spec.completions
            - name: SWEEP_ARGS                        # CHANGE: the sweep definition
              value: "--amplitudes 0,0.01,0.02,0.03 --seeds 0..100 --variants tau,no-tau,open-loop --steps 10"
          command: ["/bin/sh", "-c"]
          args:
            - >-
              set -eu;
              mkdir -p "$OUT";
              exec sim sweep $SWEEP_ARGS
              --jobs 1 --resume
              --shard auto --shard-count "$SHARD_COUNT"
              --out "$OUT/shard-$JOB_COMPLETION_INDEX"
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              cpu: "1"
              memory: 2Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: sim-sweep-data
