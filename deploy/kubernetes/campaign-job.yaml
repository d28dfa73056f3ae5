# A pamrig campaign as a Kubernetes Indexed Job: pod i runs shard i of
# `completions`, writing to a shared volume; a second Job merges the shards.
#
#   kubectl apply -f deploy/kubernetes/campaign-job.yaml
#   kubectl wait --for=condition=complete job/pamrig-campaign --timeout=4h
#   kubectl apply -f deploy/kubernetes/merge-job.yaml
#
# The image is one with the `pamrig` binary on PATH (build it from this
# repository: `cargo build --release -p pamrig`); none is published. The
# claim `pamrig-campaign` must be ReadWriteMany so every pod can write.
# SHARDS must equal `completions`.
apiVersion: batch/v1
kind: Job
metadata:
  name: pamrig-campaign
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: campaign
          image: pamrig:latest
          env:
            - name: PLANTS
              value: "240"
            - name: SEED
              value: "1"
            - name: SHARDS
              value: "8"
          command: ["/bin/sh", "-c"]
          # A shard is a pure function of the campaign and its index: a
          # retried pod starts its folder afresh.
          args:
            - >-
              rm -rf /results/shard-$JOB_COMPLETION_INDEX &&
              exec pamrig campaign --plants $PLANTS --seed $SEED
              --shard $JOB_COMPLETION_INDEX/$SHARDS --jobs 4 --no-figures
              --out /results/shard-$JOB_COMPLETION_INDEX
          resources:
            requests:
              cpu: "4"
              memory: 1Gi
            limits:
              memory: 1Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: pamrig-campaign
