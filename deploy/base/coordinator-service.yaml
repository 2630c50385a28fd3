# What the workers join (gRPC, sppm.v1.Coordinator), what Prometheus
# scrapes (/metrics) and the status page (/). Only a ready coordinator is behind it: one whose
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
    - name: status
      port: 8080
      targetPort: status
