# syntax=docker/dockerfile:1
# FAFP companion + SITL harness. The build stage runs the same cargo build CI runs; the runtime stage
# installs the harness with scripts/setup_venv, as CI does. Default command: the CI scenario set.

FROM rust:1.95-bookworm AS build
WORKDIR /src
RUN apt-get update \
 && apt-get install -y --no-install-recommends pkg-config libfontconfig1-dev libfreetype-dev \
 && rm -rf /var/lib/apt/lists/*
COPY . .
RUN cargo build --release -p companion

FROM python:3.11-slim-bookworm AS runtime
WORKDIR /fafp
RUN apt-get update \
 && apt-get install -y --no-install-recommends libfontconfig1 libfreetype6 fonts-dejavu-core \
 && rm -rf /var/lib/apt/lists/*
COPY scripts/ scripts/
COPY sitl_harness/ sitl_harness/
COPY mission_configs/ mission_configs/
COPY weights/ weights/
RUN PYTHON=python3 scripts/setup_venv
COPY --from=build /src/target/release/companion /usr/local/bin/companion
ENV FAFP_COMPANION=/usr/local/bin/companion
CMD ["scripts/ci_scenarios"]
