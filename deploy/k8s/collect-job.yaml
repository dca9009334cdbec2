# A sharded `pih collect` as a Kubernetes Indexed Job: the pod of completion index k (the
# JOB_COMPLETION_INDEX variable Kubernetes sets in it) runs shard k of SHARDS into
# /data/$RUN/shard-k on a shared volume. When the Job is complete, merge-job.yaml joins the shards:
#
#   kubectl apply -f deploy/k8s/collect-job.yaml
#   kubectl wait --for=condition=complete job/pih-collect --timeout=48h
#   kubectl apply -f deploy/k8s/merge-job.yaml
#
# What to set (each place is marked SET):
#   - image: an image holding the pih binary on its PATH and a POSIX /bin/sh (the command below
#     is a shell line). Every pod, and the merge, must run the same pih version: a collection is
#     never continued or merged across versions.
#   - claimName: a PersistentVolumeClaim with accessModes ReadWriteMany (NFS, CephFS, EFS, ...):
#     the pods run on many nodes at once. merge-job.yaml mounts the same claim. Size it for the
#     traces twice over (the shards and the merged copy); see deploy/README.md.
#   - completions and SHARDS: the number of shards; the two must be equal (the indexes are
#     0 .. completions-1, and each pod needs N to cut the episodes). At most the episodes.
#   - parallelism: how many shards run at once.
#   - RUN: the run's folder on the volume, the same in merge-job.yaml.
#   - the pih collect flags in args: the same in every pod (--controller, --episodes, --seed,
#     optionally --preset, --config, --full, --range-mm); --shard, --out and --threads are set from
#     the index and the CPU limit.
#   - resources: the CPUs of each pod; the pod runs that many threads (CPUS, from the limit).
#
# A failed or evicted pod is replaced by one that continues the same shard folder: pih collect
# keeps every finished episode there and runs only the rest.
apiVersion: batch/v1
kind: Job
metadata:
  name: pih-collect
spec:
  completionMode: Indexed
  completions: 8 # SET: the number of shards, = SHARDS below
  parallelism: 8 # SET: shards running at once
  # Pod failures allowed in all before the Job fails (each retry resumes its shard). On
  # Kubernetes 1.29 and later, backoffLimitPerIndex (with maxFailedIndexes) counts them per shard.
  backoffLimit: 16
  # Kubernetes 1.26 and later (remove it on older clusters).
  podFailurePolicy:
    rules:
      # Exit code 2: bad flags, or the shard folder holds another run (other flags, another
      # version). A retry cannot help: fail the Job at once.
      - action: FailJob
        onExitCodes:
          containerName: collect
          operator: In
          values: [2]
      # An eviction or preemption is not the shard's failure: retry without counting it.
      - action: Ignore
        onPodConditions:
          - type: DisruptionTarget
  template:
    spec:
      # podFailurePolicy needs Never; the replacement pod resumes from the volume.
      restartPolicy: Never
      containers:
        - name: collect
          image: registry.example.com/pih:0.1.0 # SET
          env:
            - name: SHARDS
              value: "8" # SET: = completions
            - name: RUN
              value: run-1 # SET: the run's folder on the volume
            # The CPU limit, rounded up to whole CPUs: the threads this pod may use.
            - name: CPUS
              valueFrom:
                resourceFieldRef:
                  containerName: collect
                  resource: limits.cpu
                  divisor: "1"
          command: ["/bin/sh", "-c"]
          # SET: the collection's flags. exec: the pod's SIGTERM reaches pih itself.
          args:
            - >-
              exec pih collect --controller linear --episodes 1000000 --seed 1
              --shard "$JOB_COMPLETION_INDEX/$SHARDS"
              --out "/data/$RUN/shard-$JOB_COMPLETION_INDEX"
              --threads "$CPUS"
          resources: # SET: the CPUs per shard; memory stays small (tens of MB)
            requests:
              cpu: "4"
              memory: 256Mi
            limits:
              cpu: "4"
              memory: 256Mi
          volumeMounts:
            - name: data
              mountPath: /data
            # With --config: mount the TOML (say from a ConfigMap) and add
            # --config /config/cell.toml to the flags above and keep it the same in every pod.
            # - name: config
            #   mountPath: /config
            #   readOnly: true
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: pih-data # SET: a ReadWriteMany claim
        # - name: config
        #   configMap:
        #     name: pih-config # kubectl create configmap pih-config --from-file=cell.toml
