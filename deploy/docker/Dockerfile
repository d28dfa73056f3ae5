# The `pamrig` binary in a slim image, for the Kubernetes campaign Jobs
# (deploy/kubernetes). Build it from the repository's root:
#
#   docker build -f deploy/docker/Dockerfile -t pamrig:0.1.0 .
#
# and load it into the cluster's nodes (or push it to your registry and
# change `image:` in the manifests). The binary links glibc only (ldd lists
# libc, libm and libgcc_s), so the runtime stage adds no packages; the plant
# files and spreads are built into it.

# Stage 1: the release build, on the toolchain the workspace asks for.
FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p pamrig \
    && install -m 0755 target/release/pamrig /usr/local/bin/pamrig

# Stage 2: glibc and the binary, run as an unprivileged user.
FROM debian:bookworm-slim
COPY --from=build /usr/local/bin/pamrig /usr/local/bin/pamrig
RUN useradd --system --uid 10001 --home-dir /results pamrig
USER 10001
WORKDIR /results
ENTRYPOINT ["pamrig"]
CMD ["--help"]
