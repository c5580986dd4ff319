# The merge of the Indexed Job's shards into /data/nightly/full, once
# job/bonefrac-generate is complete (see generate-job.yaml). A missing shard
# makes the merge refuse with exit code 2, naming it, and publish nothing;
# the pod fails and is not retried for that (podFailurePolicy FailJob).
apiVersion: batch/v1
kind: Job
metadata:
  name: bonefrac-merge
  labels: { app.kubernetes.io/name: bonefrac }
spec:
  backoffLimit: 2
  podFailurePolicy:
    rules:
      - action: FailJob            # shards missing: retrying cannot help
        onExitCodes: { containerName: bonefrac, operator: In, values: [2] }
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: bonefrac
          image: registry.example.org/bonefrac:0.1.0
          args: ["merge",
                 "/data/nightly/shard-0", "/data/nightly/shard-1",
                 "/data/nightly/shard-2", "/data/nightly/shard-3",
                 "--out", "/data/nightly/full"]
          resources:
            requests: { cpu: "2", memory: 2Gi }
            limits: { memory: 4Gi }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: bonefrac-data }
