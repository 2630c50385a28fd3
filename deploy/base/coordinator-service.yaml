# What the workers join (gRPC, sppm.v1.Coordinator) and what Prometheus
# scrapes (/metrics). Only a ready coordinator is behind it: one whose
# health says it takes joins.
apiVersion: v1
kind: Service
metadata:
  name: sppm-coordinator
  labels:
    app.kubernetes.io/component: coordinator
spec:
  selector:
    app.kubernetes.io/component: coordinator
  ports:
    - name: grpc
      port: 7100
      targetPort: grpc
    - name: metrics
      port: 9100
      targetPort: metrics
