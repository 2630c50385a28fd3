# The workers: an Indexed Job, each pod one `sppm-worker` that joins the
# coordinator's Service, advertises its pod IP for the coordinator to call
# back, waits for a coordinator that is not up yet (--join-wait), and exits
# when the render is over (--exit-when-done), which completes the Job.
# Workers need no volume: the coordinator sends them the scene.
apiVersion: batch/v1
kind: Job
metadata:
  name: sppm-workers
  labels:
    app.kubernetes.io/component: worker
spec:
  completionMode: Indexed
  completions: 2
  parallelism: 2
  backoffLimit: 6
  template:
    metadata:
      labels:
        app.kubernetes.io/component: worker
    spec:
      restartPolicy: OnFailure
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
      containers:
        - name: worker
          image: sppm
          command: ["sppm-worker"]
          args:
            - --listen
            - 0.0.0.0:7000
            - --advertise
            - $(POD_IP):7000
            - --join
            - sppm-coordinator:7100
            - --join-wait
            - "300"
            - --exit-when-done
          env:
            - name: POD_IP
              valueFrom:
                fieldRef:
                  fieldPath: status.podIP
            - name: SPPM_TOKEN
              valueFrom:
                secretKeyRef:
                  name: sppm-token
                  key: token
          ports:
            - name: grpc
              containerPort: 7000
          # SERVING from the worker's first answer: it can take a scene.
          readinessProbe:
            grpc:
              port: 7000
              service: sppm.v1.Worker
            periodSeconds: 5
          livenessProbe:
            grpc:
              port: 7000
            initialDelaySeconds: 10
            periodSeconds: 20
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              memory: 4Gi
