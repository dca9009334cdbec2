# The merge of a sharded collection written by collect-job.yaml: `pih merge` joins
# /data/$RUN/shard-0 .. shard-(SHARDS-1) into /data/$RUN/merged. Apply it once the collect Job is
# complete (kubectl wait --for=condition=complete job/pih-collect; see collect-job.yaml). pih merge
# refuses a missing, repeated or foreign shard with exit code 2 and writes nothing then.
#
# What to set (each place is marked SET): image, SHARDS, RUN and claimName as in
# collect-job.yaml. The shard folders are named one by one, not globbed, so a stale shard folder
# of another split under the same RUN is never picked up.
apiVersion: batch/v1
kind: Job
metadata:
  name: pih-merge
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.com/pih:0.1.0 # SET: the same image as the collect Job
          env:
            - name: SHARDS
              value: "8" # SET: the collect Job's completions
            - name: RUN
              value: run-1 # SET: the collect Job's RUN
            # pih merge reads and checks the traces on rayon's threads: as many as the limit.
            - name: RAYON_NUM_THREADS
              valueFrom:
                resourceFieldRef:
                  containerName: merge
                  resource: limits.cpu
                  divisor: "1"
          command: ["/bin/sh", "-c"]
          # The shard folders as arguments, built in POSIX sh ($((...)) is left alone by
          # Kubernetes' own $(VAR) expansion: no variable has such a name).
          args:
            - |
              set -eu
              set --
              i=0
              while [ "$i" -lt "$SHARDS" ]; do
                set -- "$@" "/data/$RUN/shard-$i"
                i=$((i + 1))
              done
              exec pih merge --out "/data/$RUN/merged" "$@"
          resources:
            # The merge keeps every episode's header in memory (a few hundred bytes each).
            requests:
              cpu: "4"
              memory: 2Gi
            limits:
              cpu: "4"
              memory: 2Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: pih-data # SET: the collect Job's claim
