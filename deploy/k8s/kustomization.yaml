# `kubectl apply -k deploy/k8s`: the namespace, the orchestrator daemon (Deployment + Service +
# job volume), one learner (StatefulSet + headless Service) and its actors (Deployment), and
# the shared token as the Secret devvfs-token, made from the git-ignored file token.txt here
# (create it first: deploy/README.md). Set the image's registry and tag under `images`.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: devvfs
resources:
  - namespace.yaml
  - orchestrator.yaml
  - learner.yaml
  - actors.yaml
labels:
  - pairs:
      app.kubernetes.io/part-of: devvfs
    includeSelectors: false
secretGenerator:
  - name: devvfs-token
    files:
      - token=token.txt
    type: Opaque
generatorOptions:
  disableNameSuffixHash: true   # `orchestrator k8s` output refers to it by this name
images:
  - name: devvfs
    newTag: 0.1.0
