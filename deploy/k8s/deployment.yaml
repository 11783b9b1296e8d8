# One sphd behind one address: a Deployment with one replica and a ClusterIP Service.
#
#   kubectl create secret generic sphd-auth --from-file=token=deploy/secrets/sphd_token
#   kubectl create secret generic sphd-tls --from-file=tls.crt=deploy/secrets/sphd_tls_cert \
#       --from-file=tls.key=deploy/secrets/sphd_tls_key --from-file=ca.crt=deploy/secrets/sphd_tls_ca
#   kubectl apply -f deploy/k8s/deployment.yaml
#
# (or let cert-manager write sphd-tls: a Certificate's Secret has the same three keys). The
# certificate must name "localhost" (the probes dial it inside the pod) and the names clients
# dial (sphd, sphd.<namespace>.svc, ...). Sessions live in the memory of the pod that created
# them, so this workload has exactly one replica; deploy/k8s/statefulset.yaml scales out. They
# are also kept on the PersistentVolumeClaim sphd-state (--state_dir), so a restarted or
# rescheduled pod comes back with them.
# tests/deploy/check_deploy_yaml.py checks this file against sphd's real flags and the image;
# .ci/container.sh runs the image with these args, secrets and probe commands.
# The sessions' checkpoints (--state_dir): one pod writes them (strategy Recreate), so a
# ReadWriteOnce volume does. Size it for the checkpoints of --max_total_particles: 44 bytes per
# 2D and 60 per 3D fluid particle, plus the probe logs, plus room to rewrite the largest.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: sphd-state
  labels: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd}
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests: {storage: 10Gi}
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: sphd
  labels: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd}
spec:
  replicas: 1
  # A second pod during a rolling update would be a second, empty session store behind the same
  # Service; replace the pod instead (its sessions end either way).
  strategy:
    type: Recreate
  selector:
    matchLabels: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd}
  template:
    metadata:
      labels: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd}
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
          # About 350 bytes per particle (docs/benchmarks.md measured at most 290 from 100k
          # particles on) plus frame buffers: 8 M particles fit in 6 GiB.
          resources:
            requests: {cpu: "4", memory: 6Gi}
            limits: {cpu: "4", memory: 6Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          # The gRPC health service (grpc.health.v1.Health/Check) through sphctl: the kubelet's
          # own grpc probe cannot speak TLS. sphd turns NOT_SERVING on SIGTERM, so readiness
          # takes the pod out of the Service before it stops.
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
        - name: state
          persistentVolumeClaim: {claimName: sphd-state}
---
apiVersion: v1
kind: Service
metadata:
  name: sphd
  labels: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd}
spec:
  type: ClusterIP
  selector: {app.kubernetes.io/name: sphd, app.kubernetes.io/instance: sphd}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc, protocol: TCP, appProtocol: grpc}
