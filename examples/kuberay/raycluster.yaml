# A Ray cluster on Kubernetes (KubeRay operator, ray.io/v1) for `crowdtrack batch`: a head that only
# schedules (num-cpus 0) and a group of 8-core workers, all mounting one ReadWriteMany volume at /data
# (the manifest's videos and --out). The image is rayproject/ray with torch and crowdtrack installed
# (docs/batch.md). Run the batch on the head pod:
#   ray job submit --address http://localhost:8265 -- crowdtrack batch /data/flights --out /data/runs --address auto
# Not tested on a cluster in this repository's CI.
apiVersion: ray.io/v1
kind: RayCluster
metadata:
  name: crowdtrack
spec:
  rayVersion: "2.61.0"
  enableInTreeAutoscaling: true
  headGroupSpec:
    rayStartParams:
      num-cpus: "0"
      dashboard-host: "0.0.0.0"
    template:
      spec:
        containers:
          - name: ray-head
            image: registry.example.org/crowdtrack-ray:0.2.0
            resources:
              requests: {cpu: "2", memory: 4Gi}
              limits: {cpu: "2", memory: 4Gi}
            ports:
              - {containerPort: 6379, name: gcs-server}
              - {containerPort: 8265, name: dashboard}
              - {containerPort: 10001, name: client}
            volumeMounts:
              - {name: data, mountPath: /data}
        volumes:
          - name: data
            persistentVolumeClaim: {claimName: crowdtrack-data}
  workerGroupSpecs:
    - groupName: cpu-workers
      replicas: 4
      minReplicas: 1
      maxReplicas: 16
      rayStartParams:
        num-cpus: "8"
      template:
        spec:
          containers:
            - name: ray-worker
              image: registry.example.org/crowdtrack-ray:0.2.0
              resources:
                requests: {cpu: "8", memory: 16Gi}
                limits: {cpu: "8", memory: 16Gi}
              volumeMounts:
                - {name: data, mountPath: /data}
          volumes:
            - name: data
              persistentVolumeClaim: {claimName: crowdtrack-data}
---
# The shared volume: any storage class that offers ReadWriteMany (NFS, EFS, Filestore, Azure Files).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: crowdtrack-data
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 500Gi
