# One distributed PPO run's learner (here CartPole-v1 with the zoo preset; edit the args, or
# render a job spec's runs with `orchestrator k8s`): gRPC on 0.0.0.0:50051 with the shared
# token, checkpoints, progress and metrics in its own volume (/data/run). Its actors
# (actors.yaml) reach it through the headless Service devvfs-learner. A learner that has
# finished its budget exits 0 and the StatefulSet starts it again, which starts the run
# over into the same folder: scale it to 0 once it is done (deploy/README.md).
apiVersion: v1
kind: Service
metadata:
  name: devvfs-learner
  labels:
    app.kubernetes.io/name: devvfs-learner
    app.kubernetes.io/component: learner
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector:
    app.kubernetes.io/name: devvfs-learner
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: grpc
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: devvfs-learner
  labels:
    app.kubernetes.io/name: devvfs-learner
    app.kubernetes.io/component: learner
spec:
  serviceName: devvfs-learner
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: devvfs-learner
  template:
    metadata:
      labels:
        app.kubernetes.io/name: devvfs-learner
        app.kubernetes.io/component: learner
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        fsGroup: 65532
      terminationGracePeriodSeconds: 60   # the learner checkpoints on SIGTERM, then exits 0
      containers:
        - name: learner
          image: devvfs:0.1.0
          command: [/usr/local/bin/learner]
          args:
            - --env
            - CartPole-v1
            - --preset
            - zoo
            - --seed
            - "1"
            - --steps
            - "100000"
            - --out
            - /data/run
            - --listen
            - "0.0.0.0:50051"
            - --checkpoint-every
            - "5"
            - --min-actors
            - "2"
            - --run-json
            - '{"num_envs": 4}'          # environments per actor
            - --token-file
            - /etc/devvfs/token/token
            - --no-shm                   # actors are in other pods: gRPC only
          ports:
            - name: grpc
              containerPort: 50051
          readinessProbe:
            tcpSocket:
              port: grpc
            periodSeconds: 5
          resources:
            requests:
              cpu: "1"
              memory: 2Gi
            limits:
              cpu: "1"
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - name: data
              mountPath: /data
            - name: token
              mountPath: /etc/devvfs/token
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: token
          secret:
            secretName: devvfs-token
            defaultMode: 256            # 0400; the kubelet adds group read for fsGroup 65532
        - name: tmp
          emptyDir: {}
  volumeClaimTemplates:
    - metadata:
        name: data
        labels:
          app.kubernetes.io/name: devvfs-learner
          app.kubernetes.io/component: learner
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests:
            storage: 10Gi
