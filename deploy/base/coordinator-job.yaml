# The coordinator: `sppm render` listening for workers (--workers 0: only
# those that join), writing to the data volume, with Prometheus metrics and
# the live status page (which, off loopback, needs the token: ?token=T).
# The Job ends when the render does: its iterations, --time-limit or
# --target-error. The token comes from the Secret sppm-token (SPPM_TOKEN).
# The checkpoint on the volume is resumed when it is there: to render other
# settings into the same volume, delete /data/out/render.checkpoint first
# (a checkpoint of other settings is refused, by name).
apiVersion: batch/v1
kind: Job
metadata:
  name: sppm-coordinator
  labels:
    app.kubernetes.io/component: coordinator
spec:
  # A coordinator that fails, or whose node goes, is run again and carries
  # on from its checkpoint (--resume-if-present); the workers join it again.
  backoffLimit: 3
  template:
    metadata:
      labels:
        app.kubernetes.io/component: coordinator
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9100"
        prometheus.io/path: /metrics
    spec:
      restartPolicy: OnFailure
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        fsGroup: 65532
      containers:
        - name: coordinator
          image: sppm
          command: ["sppm"]
          args:
            - render
            - /opt/sppm/scenes/cornell-box/scene.gltf
            - --out
            - /data/out/render.exr
            - --checkpoint
            - /data/out/render.checkpoint
            - --resume-if-present
            - --listen
            - 0.0.0.0:7100
            - --workers
            - "0"
            - --metrics
            - 0.0.0.0:9100
            - --status
            - 0.0.0.0:8080
          env:
            - name: SPPM_TOKEN
              valueFrom:
                secretKeyRef:
                  name: sppm-token
                  key: token
          ports:
            - name: grpc
              containerPort: 7100
            - name: metrics
              containerPort: 9100
            - name: status
              containerPort: 8080
          # SERVING while the render takes joins.
          readinessProbe:
            grpc:
              port: 7100
              service: sppm.v1.Coordinator
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 7100
            initialDelaySeconds: 10
            periodSeconds: 20
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              memory: 4Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: sppm-data
