# The orchestrator daemon: `orchestrator serve` on 0.0.0.0:50061 (gRPC status: submit, status,
# watch, cancel), token auth from the devvfs-token Secret. Jobs submitted to it run in this pod
# with the local launcher (its binaries are beside it in the image); their job folders land on
# the devvfs-jobs volume under /data (the working directory, so a spec's `output: out/jobs`
# is /data/out/jobs). Submit from inside the pod (`kubectl exec`) so the working directory is
# the pod's; follow status from anywhere through the Service (deploy/README.md).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: devvfs-jobs
  labels:
    app.kubernetes.io/name: devvfs-orchestrator
    app.kubernetes.io/component: orchestrator
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 20Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: devvfs-orchestrator
  labels:
    app.kubernetes.io/name: devvfs-orchestrator
    app.kubernetes.io/component: orchestrator
spec:
  replicas: 1
  strategy:
    type: Recreate            # one daemon per job volume (ReadWriteOnce)
  selector:
    matchLabels:
      app.kubernetes.io/name: devvfs-orchestrator
  template:
    metadata:
      labels:
        app.kubernetes.io/name: devvfs-orchestrator
        app.kubernetes.io/component: orchestrator
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        fsGroup: 65532
      terminationGracePeriodSeconds: 60   # the daemon cancels its jobs; learners checkpoint on SIGTERM
      containers:
        - name: orchestrator
          image: devvfs:0.1.0
          command: [/usr/local/bin/orchestrator]
          args: [serve, --listen, "0.0.0.0:50061", --token-file, /etc/devvfs/token/token]
          workingDir: /data
          ports:
            - name: grpc
              containerPort: 50061
          readinessProbe:
            tcpSocket:
              port: grpc
            periodSeconds: 5
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              cpu: "2"
              memory: 4Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - name: jobs
              mountPath: /data
            - name: token
              mountPath: /etc/devvfs/token
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: jobs
          persistentVolumeClaim:
            claimName: devvfs-jobs
        - name: token
          secret:
            secretName: devvfs-token
            defaultMode: 256            # 0400; the kubelet adds group read for fsGroup 65532
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: devvfs-orchestrator
  labels:
    app.kubernetes.io/name: devvfs-orchestrator
    app.kubernetes.io/component: orchestrator
spec:
  selector:
    app.kubernetes.io/name: devvfs-orchestrator
  ports:
    - name: grpc
      port: 50061
      targetPort: grpc
      appProtocol: grpc
