# Everything of devvfs lives in this namespace (kustomization.yaml sets it on every object).
apiVersion: v1
kind: Namespace
metadata:
  name: devvfs
  labels:
    app.kubernetes.io/name: devvfs
