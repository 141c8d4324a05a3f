# agglo: one entry point for building, testing, benchmarking and running.
#   make demo   the main job on its small embedded default (pipeline demo)
#   make test   the test suite (what CI runs): cargo tests, then make smoke
#   make smoke  the whole pipeline at reduced size (configs/smoke.json)
#   make all    the full study (configs/paper.json); prints its expected wall time first
#   make bench  performance figures
#   make fuzz   5,000 seeded mutations of each input file and config (CI runs a few hundred)
# Each target first makes sure the system libraries are present (HDF5 via
# Debian's libhdf5-dev, found through pkg-config), installing them if not.

CARGO ?= cargo
SUDO := $(shell [ "$$(id -u)" = "0" ] || echo sudo)
DEMO_OUT ?= demo-out
SMOKE_OUT ?= smoke-out
STUDY_OUT ?= study-out
JOBS ?= 1

.PHONY: all demo smoke test bench fuzz deps build clean paraview-check paraview-install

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
	# The benches and examples are not built by cargo test; compile them so a
	# change that breaks one fails here, not at the next make bench.
	$(CARGO) build --workspace --benches --examples
	$(MAKE) smoke

# The whole pipeline on small agglomerates at 24³ (about a minute), from scratch.
smoke: deps
	$(CARGO) build --release -p pipeline
	rm -rf $(SMOKE_OUT)
	./target/release/pipeline run --config configs/smoke.json --out $(SMOKE_OUT)
	$(MAKE) paraview-install
	pvbatch scripts/check_xdmf.py $(CURDIR)/$(SMOKE_OUT)/results/B.2/fields_t0006.000.xmf $(CURDIR)/$(SMOKE_OUT)/results/B.2/particles_t0006.000.xmf

demo: deps
	$(CARGO) build --release -p pipeline
	./target/release/pipeline demo --out $(DEMO_OUT)
	@echo "demo: open $(DEMO_OUT)/report.html; ParaView files in $(DEMO_OUT)/results/<case>/*.xmf"

bench: deps
	$(CARGO) bench -p dem --bench dem_throughput
	$(CARGO) bench -p dem --bench exchange
	$(CARGO) bench -p shear-collide --bench flow_step
	$(CARGO) bench -p turb-agglom --bench spectral_step

# Damaged inputs: seeded mutations (flips, overwrites, truncations, zeroed
# blocks, swapped blocks, header bytes) of the shipped G1 file, a run file, a
# checkpoint and an unsealed file of an earlier build, and of the JSON
# configs; prints per reader what was tried, refused and accepted.
FUZZ_MUTATIONS ?= 5000
fuzz: deps
	AGGLO_FUZZ_MUTATIONS=$(FUZZ_MUTATIONS) $(CARGO) test --release -p pipeline --test fuzz_files --test corrupt_json -- --nocapture --test-threads 1

# ParaView (pvbatch) for the headless check that the XDMF files open:
# Debian's paraview + python3-paraview, installed when missing.
paraview-install:
	@if ! command -v pvbatch >/dev/null 2>&1 || ! pvbatch --version >/dev/null 2>&1; then \
	  echo "make: installing Debian's paraview and python3-paraview for the XDMF check"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends paraview python3-paraview; \
	fi

# Open the demo's XDMF output with ParaView's XDMF 3 reader (headless pvbatch).
paraview-check: demo paraview-install
	pvbatch scripts/check_xdmf.py $(CURDIR)/$(DEMO_OUT)/results/B.2/fields_t0012.000.xmf $(CURDIR)/$(DEMO_OUT)/results/B.2/particles_t0012.000.xmf

# The full study at the study's resolution on the shipped grown agglomerates
# (configs/paper.json). Prints the expected wall time first.
all: deps
	$(CARGO) build --release -p pipeline
	./target/release/pipeline estimate --config configs/paper.json --out $(STUDY_OUT)
	./target/release/pipeline run --config configs/paper.json --out $(STUDY_OUT) -j $(JOBS)

clean:
	$(CARGO) clean
	rm -rf $(DEMO_OUT) $(SMOKE_OUT)
