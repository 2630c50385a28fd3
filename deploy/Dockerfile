# The sppm image: both binaries and the scenes, on Debian's slim base.
# Build from the repository's root:
#   docker build -f deploy/Dockerfile -t sppm:0.1.0 .
# The build steps are deploy/build.sh, which CI runs too.
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
RUN deploy/build.sh /opt/sppm

FROM debian:bookworm-slim
COPY --from=build /opt/sppm /opt/sppm
ENV PATH=/opt/sppm/bin:$PATH
# The manifests run it as this user, never as root.
USER 65532:65532
WORKDIR /data
CMD ["sppm", "--help"]
