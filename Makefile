# agglo: one entry point for building, testing, benchmarking and running.
#   make demo   the main job on its small embedded default
#   make test   the test suite (what CI runs)
#   make bench  performance figures
# Each target first makes sure the system libraries are present (HDF5 via
# Debian's libhdf5-dev, found through pkg-config), installing them if not.

CARGO ?= cargo
SUDO := $(shell [ "$$(id -u)" = "0" ] || echo sudo)
DEMO_OUT ?= demo-out

.PHONY: all demo test bench deps build clean paraview-check

deps:
	@if ! pkg-config --exists hdf5 2>/dev/null; then \
	  echo "make: installing libhdf5-dev and pkg-config (HDF5 is needed by the file formats)"; \
	  $(SUDO) apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq libhdf5-dev pkg-config; \
	fi
	@pkg-config --exists hdf5 || { echo "make: HDF5 not found through pkg-config after installing libhdf5-dev" >&2; exit 1; }

build: deps
	$(CARGO) build --release --workspace --all-targets

test: deps
	$(CARGO) test --workspace

demo: deps
	$(CARGO) build --release -p turb-agglom -p dem --example collide
	mkdir -p $(DEMO_OUT)
	./target/release/turb-agglom synth --n 328 --rg-over-d 4.81 --df 2.27 --seed 1 --out $(DEMO_OUT)/g1.h5
	./target/release/examples/collide --agglomerate $(DEMO_OUT)/g1.h5 --speed 0.5 --time 0.5 --out $(DEMO_OUT)
	@echo "demo: outputs in $(DEMO_OUT)/ (g1.h5: synthetic G1 agglomerate; collision.h5: the collided pair; particles.xmf: open in ParaView)"

bench: deps
	$(CARGO) bench -p dem --bench dem_throughput
	$(CARGO) bench -p shear-collide --bench flow_step

# Open the demo's XDMF output with ParaView's XDMF 3 reader (headless pvbatch).
# Installs Debian's paraview + python3-paraview (large) when pvbatch is missing.
paraview-check: demo
	@if ! python3 -c 'import sys' || ! command -v pvbatch >/dev/null 2>&1 || ! pvbatch --version >/dev/null 2>&1; then \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends paraview python3-paraview; \
	fi
	pvbatch scripts/check_xdmf.py $(CURDIR)/$(DEMO_OUT)/particles.xmf

all:
	@echo "make all (the full study) needs the stage tools (issues 4, 5, 7), which are not implemented yet." >&2
	@exit 3

clean:
	$(CARGO) clean
	rm -rf $(DEMO_OUT)
