# groovefoil on Debian 13 (dolfinx 0.9.0). The image runs exactly the Makefile's install steps
# (`make setup`: Debian packages, OpenBLAS for MUMPS, .venv with system site packages, editable
# install) and then the default scene (`make run`).
FROM debian:trixie
ENV DEBIAN_FRONTEND=noninteractive
RUN apt-get update && apt-get install -y --no-install-recommends make ca-certificates \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /groovefoil
COPY . .
RUN make setup
CMD ["make", "run"]
