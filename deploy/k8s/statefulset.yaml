# Scale-out: several sphd replicas, each with its own stable address, and every session pinned
# to the replica that created it.
#
#   (the two Secrets as in deployment.yaml; the certificate also names
#    *.sphd-replicas.<namespace>.svc.cluster.local)
#   kubectl apply -f deploy/k8s/statefulset.yaml
#
# A session lives in one replica's memory, and on that replica's own volume (--state_dir, a
# PersistentVolumeClaim per replica); there is no shared store and no forwarding. The
# headless Service gives each pod a DNS name of its own,
#   sphd-0.sphd-replicas.<namespace>.svc.cluster.local:50051, sphd-1..., sphd-2...
# A client creates a session on a replica it picks and keeps the pair (replica address,
# session name), e.g. "sphd-1.sphd-replicas.sim.svc.cluster.local:50051 sessions/0123abcdef01",
# as its handle; every later call goes to that address. When a replica restarts (a crash, an OOM
# kill, a rollout, a node drain, a deleted pod) calls fail UNAVAILABLE while it is down; it comes
# back under the same name with its volume and its sessions, each at its last checkpoint
# (docs/deployment.md, Scaling out).
# The pod template is the same as deployment.yaml's (tests/deploy/check_deploy_yaml.py
# checks that, and checks both against sphd's real flags).
apiVersion: v1
kind: Service
metadata:
  name: sphd-replicas
  labels: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd-replicas}
spec:
  clusterIP: None  # headless: one DNS record per pod, no load balancing
  publishNotReadyAddresses: false
  selector: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd-replicas}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc, protocol: TCP, appProtocol: grpc}
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: sphd
  labels: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd-replicas}
spec:
  serviceName: sphd-replicas
  replicas: 3
  # Replicas share nothing: start and stop them all at once, not one by one.
  podManagementPolicy: Parallel
  updateStrategy:
    type: RollingUpdate
  selector:
    matchLabels: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd-replicas}
  template:
    metadata:
      labels: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd-replicas}
    spec:
      # Longer than --shutdown_grace below, so that SIGTERM, not SIGKILL, ends sphd.
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      # One replica per node: a node that goes away takes one replica's sessions, not several.
      affinity:
        podAntiAffinity:
          preferredDuringSchedulingIgnoredDuringExecution:
            - weight: 100
              podAffinityTerm:
                topologyKey: kubernetes.io/hostname
                labelSelector:
                  matchLabels: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd-replicas}
      containers:
        - name: sphd
          image: sphd:0.1.0  # deploy/Dockerfile, pushed to your registry
          imagePullPolicy: IfNotPresent
          # Appended to the image's entrypoint: sphd --listen=0.0.0.0:50051 --state_dir=/var/lib/sphd
          args:
            - --core_budget=4  # = the CPU limit: sphd cannot see the cgroup's quota
            - --threads_per_session=2
            - --max_total_particles=8000000
            - --auth_token_file=/etc/sphd/auth/token
            - --tls_cert_file=/etc/sphd/tls/tls.crt
            - --tls_key_file=/etc/sphd/tls/tls.key
            - --shutdown_grace=10
            # Sessions kept on the volume below, written every 300 s and at SIGTERM, restored at
            # start (docs/service.md, "Sessions that survive a restart").
            - --state_dir=/var/lib/sphd
          ports:
            - {name: grpc, containerPort: 50051, protocol: TCP}
          resources:
            requests: {cpu: "4", memory: 6Gi}
            limits: {cpu: "4", memory: 6Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          # sphd restores every session in --state_dir before it listens: until the first
          # health check answers, the startup probe (up to 60 x 5 s = 300 s, enough for the 8 M
          # particles' files at 10 s per million) holds off the liveness probe, which would
          # otherwise kill a replica still reading its sessions back.
          startupProbe:
            exec:
              command: [/usr/local/bin/sphctl, --server, "localhost:50051", --tls-ca,
                        /etc/sphd/tls/ca.crt, --timeout, "2", health]
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 60
          readinessProbe:
            exec:
              command: [/usr/local/bin/sphctl, --server, "localhost:50051", --tls-ca,
                        /etc/sphd/tls/ca.crt, --timeout, "2", health]
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            exec:
              command: [/usr/local/bin/sphctl, --server, "localhost:50051", --tls-ca,
                        /etc/sphd/tls/ca.crt, --timeout, "2", health]
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          volumeMounts:
            - {name: auth, mountPath: /etc/sphd/auth, readOnly: true}
            - {name: tls, mountPath: /etc/sphd/tls, readOnly: true}
            - {name: state, mountPath: /var/lib/sphd}
      volumes:
        - name: auth
          secret: {secretName: sphd-auth, defaultMode: 0440}
        - name: tls
          secret: {secretName: sphd-tls, defaultMode: 0440}
  # One volume per replica, kept across restarts, rollouts and rescheduling: sphd-N's sessions
  # come back on sphd-N. Size it for the checkpoints of --max_total_particles: 44 bytes per 2D
  # and 60 per 3D fluid particle, plus the probe logs, plus room to rewrite the largest.
  volumeClaimTemplates:
    - metadata:
        name: state
        labels: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd-replicas}
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests: {storage: 10Gi}
---
# Voluntary disruptions (node drains, cluster upgrades) take one replica's sessions at a time.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: sphd-replicas
spec:
  maxUnavailable: 1
  selector:
    matchLabels: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd-replicas}
