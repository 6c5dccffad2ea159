# Merge of the shards of cluster/k8s/sweep-job.yaml, into $OUT/merged (runs.csv, success.csv,
# success.png, the same bytes as a single-machine `sim sweep`).
# Apply only after the sweep Job is Complete:
#   kubectl wait --for=condition=complete --timeout=24h job/sim-sweep && kubectl apply -f merge-job.yaml
# OUT and image must be the ones of sweep-job.yaml. For an incomplete study, add --allow-partial.
apiVersion: batch/v1
kind: Job
metadata:
  name: sim-sweep-merge
  labels:
    app: sim-sweep
    part: merge
spec:
  completions: 1
  backoffLimit: 0
  ttlSecondsAfterFinished: 604800
  template:
    metadata:
      labels:
        app: sim-sweep
        part: merge
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.org/lab/sim:latest   # CHANGE: same image as the sweep
          imagePullPolicy: IfNotPresent
          env:
            - name: OUT
              value: /data/study-001                  # CHANGE: same as the sweep Job
          command: ["/bin/sh", "-c"]
          args:
            - >-
              set -eu;
              exec sim sweep merge "$OUT"/shard-* --out "$OUT/merged"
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
