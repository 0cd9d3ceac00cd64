# groovefoil: set-up, tests and the default run on Debian 12 (dolfinx 0.5.2) or 13 (dolfinx 0.9.0).
SHELL := /bin/bash
.DEFAULT_GOAL := test

# OpenMPI refuses to run as root without these; keep MPI on the loopback interface.
export OMPI_ALLOW_RUN_AS_ROOT := 1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM := 1
export OMPI_MCA_btl_tcp_if_include := lo
export OMPI_MCA_oob_tcp_if_include := lo
export OMPI_MCA_rmaps_base_oversubscribe := 1
export PRTE_MCA_rmaps_default_mapping_policy := :oversubscribe
export OMP_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1

APT_PACKAGES := python3-dolfinx-real python3-gmsh python3-h5py python3-scipy python3-matplotlib \
                python3-pytest python3-venv python3-setuptools python3-pip libopenblas0-pthread \
                openmpi-bin
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.groovefoil-installed
NP ?= 2
OUT ?= results

.PHONY: setup system test test-serial test-mpi test-long run clean

setup: $(STAMP)

# Debian packages: apt-get update only when something is missing (idempotent, quick when done).
system:
	@missing=$$(for p in $(APT_PACKAGES); do dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "ok installed" || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages: $$missing"; \
	  apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $$missing; \
	fi
	@# MUMPS is slow with the reference BLAS: select OpenBLAS through Debian's alternatives.
	@for lib in libblas.so.3 liblapack.so.3; do \
	  alt=$$(update-alternatives --list $$lib-x86_64-linux-gnu 2>/dev/null | grep openblas | head -1); \
	  [ -n "$$alt" ] && update-alternatives --set $$lib-x86_64-linux-gnu $$alt >/dev/null || true; \
	done

$(STAMP): pyproject.toml Makefile
	@$(MAKE) --no-print-directory system
	@[ -x $(PY) ] || /usr/bin/python3 -m venv --system-site-packages $(VENV)
	$(PY) -m pip install -q --no-deps --no-build-isolation --no-index -e .
	$(PY) -c "import dolfinx, gmsh, h5py, petsc4py; print('dolfinx', dolfinx.__version__, 'gmsh', gmsh.__version__)"
	@touch $(STAMP)

test: test-serial test-mpi

test-serial: setup
	$(PY) -m pytest -q -m "not long" tests

test-mpi: setup
	mpirun -n 2 $(PY) -m pytest -q -m "not serial_only and not long" -p no:cacheprovider --color=no tests

test-long: setup
	$(PY) -m pytest -q -m long tests

RUN_ARGS ?=
run: setup
	cd runs && mpirun -n $(NP) ../$(PY) run_full_width.py --out $(abspath $(OUT)) $(RUN_ARGS)

clean:
	rm -rf $(VENV) results .pytest_cache
