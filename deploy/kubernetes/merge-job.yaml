# Joins the shards of deploy/kubernetes/campaign-job.yaml into
# /results/$CAMPAIGN/all (results, summary and figures). Apply it once that
# Job is complete, with the same CAMPAIGN. An existing all/ is refused; add
# --force to the command to replace it.
apiVersion: batch/v1
kind: Job
metadata:
  name: pamrig-campaign-merge
spec:
  backoffLimit: 1
  template:
    spec:
      restartPolicy: Never
      # The image runs as uid 10001: the claim's files are made its group's.
      securityContext:
        fsGroup: 10001
      containers:
        - name: merge
          image: pamrig:0.1.0
          imagePullPolicy: IfNotPresent
          env:
            - name: CAMPAIGN
              value: "campaign-1"
          command: ["/bin/sh", "-c"]
          args:
            - exec pamrig campaign merge /results/$CAMPAIGN/shard-* --out /results/$CAMPAIGN/all
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: pamrig-campaign
