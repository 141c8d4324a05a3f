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
	$(CARGO) build --release -p dem -p turb-agglom -p shear-collide --bins --examples
	mkdir -p $(DEMO_OUT)
	./target/release/turb-agglom synth --n 328 --rg-over-d 4.81 --df 2.27 --seed 1 --out $(DEMO_OUT)/g1.h5
	./target/release/shear-collide pair --agglomerate $(DEMO_OUT)/g1.h5 --ad 666 --da-over-rg0 0.52 \
	  --grid 32 --t-end 12 --diag-every 0.5 --snapshot-every 2 --case demo-pair --out $(DEMO_OUT)/pair --force
	./target/release/examples/summarise_run $(DEMO_OUT)/pair/run.h5
	@echo "demo: outputs in $(DEMO_OUT)/ (g1.h5: synthetic G1 agglomerate; pair/run.h5: the run file; pair/fields_t0012.000.xmf: open in ParaView)"

bench: deps
	$(CARGO) bench -p dem --bench dem_throughput
	$(CARGO) bench -p shear-collide --bench flow_step

# Open the demo's XDMF output with ParaView's XDMF 3 reader (headless pvbatch).
# Installs Debian's paraview + python3-paraview (large) when pvbatch is missing.
paraview-check: demo
	@if ! python3 -c 'import sys' || ! command -v pvbatch >/dev/null 2>&1 || ! pvbatch --version >/dev/null 2>&1; then \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends paraview python3-paraview; \
	fi
	./target/release/examples/collide --agglomerate $(DEMO_OUT)/g1.h5 --speed 0.5 --time 0.5 --out $(DEMO_OUT)/vacuum
	pvbatch scripts/check_xdmf.py $(CURDIR)/$(DEMO_OUT)/vacuum/particles.xmf $(CURDIR)/$(DEMO_OUT)/pair/fields_t0012.000.xmf

all:
	@echo "make all (the full study) needs stage 1 and the pipeline (issues 5, 7), which are not implemented yet." >&2
	@exit 3

clean:
	$(CARGO) clean
	rm -rf $(DEMO_OUT)
