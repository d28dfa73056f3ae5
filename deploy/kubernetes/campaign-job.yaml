# A pamrig campaign as a Kubernetes Indexed Job: pod i runs shard i of
# `completions`, writing to a shared volume; a second Job merges the shards.
#
#   kubectl apply -f deploy/kubernetes/campaign-job.yaml
#   kubectl wait --for=condition=complete job/pamrig-campaign --timeout=4h
#   kubectl apply -f deploy/kubernetes/merge-job.yaml
#
# The image is deploy/docker/Dockerfile's, built from this repository and
# loaded into the nodes (none is published):
#
#   docker build -f deploy/docker/Dockerfile -t pamrig:0.1.0 .
#
# `imagePullPolicy: IfNotPresent` runs the node's copy; to pull from a
# registry instead, push the image there and change `image:`.
# `backoffLimitPerIndex` (each shard retried on its own) needs Kubernetes
# 1.29 or later (beta and on by default since 1.29, GA in 1.33); on an older
# cluster delete that line and use `backoffLimit`.
# The claim `pamrig-campaign` must be ReadWriteMany so every pod can write.
# SHARDS must equal `completions`. The shards go to /results/$CAMPAIGN, so a
# reused claim never mixes them with another campaign's: give each campaign
# its own CAMPAIGN (and the merge Job the same).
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
      # The image runs as uid 10001: the claim's files are made its group's.
      securityContext:
        fsGroup: 10001
      containers:
        - name: campaign
          image: pamrig:0.1.0
          imagePullPolicy: IfNotPresent
          env:
            - name: CAMPAIGN
              value: "campaign-1"
            - name: PLANTS
              value: "240"
            - name: SEED
              value: "1"
            - name: SHARDS
              value: "8"
          command: ["/bin/sh", "-c"]
          # A shard is a pure function of the campaign and its index: a
          # retried pod starts its folder afresh. A campaign already merged
          # in the claim is refused.
          args:
            - >-
              if [ -e /results/$CAMPAIGN/all ]; then
              echo "/results/$CAMPAIGN/all already holds a merged campaign" >&2; exit 2; fi &&
              rm -rf /results/$CAMPAIGN/shard-$JOB_COMPLETION_INDEX &&
              mkdir -p /results/$CAMPAIGN &&
              exec pamrig campaign --plants $PLANTS --seed $SEED
              --shard $JOB_COMPLETION_INDEX/$SHARDS --jobs 4 --no-figures
              --out /results/$CAMPAIGN/shard-$JOB_COMPLETION_INDEX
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
