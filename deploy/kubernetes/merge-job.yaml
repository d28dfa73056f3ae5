# Joins the shards of deploy/kubernetes/campaign-job.yaml into /results/all
# (results, summary and figures). Apply it once that Job is complete.
apiVersion: batch/v1
kind: Job
metadata:
  name: pamrig-campaign-merge
spec:
  backoffLimit: 1
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: pamrig:latest
          command: ["/bin/sh", "-c"]
          args:
            - exec pamrig campaign merge /results/shard-* --out /results/all
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: pamrig-campaign
