# A sweep as a Kubernetes Indexed Job: 8 pods, each one shard of seeds 11..30
# (`--shard auto/8` reads JOB_COMPLETION_INDEX, 0..7, as shards 1..8), on a volume every pod
# and the merge share; then a second Job merges the shards into the aggregate. Build the image
# from this repository (the release binaries under /mdb/target/release); the lives are the same
# as on a laptop, byte for byte.
#
#   kubectl apply -f docs/kubernetes-sweep.yaml -l part=shards
#   kubectl wait --for=condition=complete job/mdb-sweep --timeout=2h
#   kubectl apply -f docs/kubernetes-sweep.yaml -l part=merge
apiVersion: batch/v1
kind: Job
metadata:
  name: mdb-sweep
  labels: {part: shards}
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2        # a pod that fails is retried; its lives resume from their checkpoints
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: mdb:latest
          workingDir: /mdb
          command: ["sh", "-c"]
          args:
            - >-
              exec ./target/release/orchestrator sweep --seeds 11..30 --jobs 2
              --shard auto/8 --dir /runs/sweep/shard-$((JOB_COMPLETION_INDEX + 1))
          resources: {requests: {cpu: "2", memory: 1Gi}}
          volumeMounts: [{name: runs, mountPath: /runs}]
      volumes:
        - name: runs
          persistentVolumeClaim: {claimName: mdb-runs}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: mdb-sweep-merge
  labels: {part: merge}
spec:
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: mdb:latest
          workingDir: /mdb
          command: ["sh", "-c"]
          args:
            - exec ./target/release/orchestrator sweep --merge /runs/sweep/shard-1 /runs/sweep/shard-2 /runs/sweep/shard-3 /runs/sweep/shard-4 /runs/sweep/shard-5 /runs/sweep/shard-6 /runs/sweep/shard-7 /runs/sweep/shard-8 --dir /runs/sweep
          volumeMounts: [{name: runs, mountPath: /runs}]
      volumes:
        - name: runs
          persistentVolumeClaim: {claimName: mdb-runs}
