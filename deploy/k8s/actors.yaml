# The learner's actors: `kubectl -n devvfs scale deployment/devvfs-actor --replicas=N`. Each
# joins the learner through its Service's DNS name over gRPC with the shared token, registers,
# and streams rollouts; the learner waits for --min-actors before its first round, drops an
# actor silent for --actor-timeout-s, and a new or restarted actor joins the next round.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: devvfs-actor
  labels:
    app.kubernetes.io/name: devvfs-actor
    app.kubernetes.io/component: actor
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: devvfs-actor
  template:
    metadata:
      labels:
        app.kubernetes.io/name: devvfs-actor
        app.kubernetes.io/component: actor
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        fsGroup: 65532          # the token file's group
      containers:
        - name: actor
          image: devvfs:0.1.0
          command: [/usr/local/bin/actor]
          args:
            - --learner
            - http://devvfs-learner.devvfs.svc.cluster.local:50051
            - --name
            - $(POD_NAME)
            - --transport
            - grpc
            - --give-up-after-s
            - "600"                      # the learner may start after its actors
            - --token-file
            - /etc/devvfs/token/token
          env:
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              cpu: "1"
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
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
