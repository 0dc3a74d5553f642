# Quick start: set up, build, and run the stages on the bundled samples.
#   make -C pipelines/quickstart          # install HDF5 if missing, build, mesh + flow + relperm the samples
#   make -C pipelines/quickstart test     # install HDF5 if missing, run both test tiers (fast first)
#   make -C pipelines/quickstart test-fast        # the fast tier: cargo test --release
#   make -C pipelines/quickstart test-validation  # the slow tier: cargo test --release -- --ignored
ROOT    := $(abspath $(CURDIR)/../..)
PK      := $(ROOT)/target/release/porekit
OUT     := $(CURDIR)/out
SAMPLES := $(ROOT)/samples

.PHONY: all deps build test test-fast test-validation clean
all: $(OUT)/pack2d-flow/flow.json $(OUT)/spheres64-flow/flow.json $(OUT)/drain2d/relperm.json
	@echo; echo "== results"; \
	for f in $(filter %flow.json,$^); do python3 -c "import json,sys; d=json.load(open(sys.argv[1])); k = d['permeability_m2']; print(sys.argv[1], 'k =', '%.4e %s' % (k, d['units']['permeability_m2']), ('= %.4e mD' % d['permeability_mD']) if 'permeability_mD' in d else '', 'converged' if d['converged'] else 'NOT converged')" $$f; done; \
	python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(sys.argv[1], 'S_w residual =', '%.4f' % d['residual_saturation'], 'recovery =', '%.4f' % d['recovery_factor'], '(short demo run: not converged)' if not d['converged'] else '')" $(OUT)/drain2d/relperm.json

# System library for the hdf5 crate (Debian/Ubuntu).
deps:
	@if ! dpkg -s libhdf5-dev >/dev/null 2>&1 || ! command -v pkg-config >/dev/null 2>&1; then \
		echo "installing libhdf5-dev and pkg-config"; \
		SUDO=$$( [ "$$(id -u)" -eq 0 ] || echo sudo ); \
		$$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq libhdf5-dev pkg-config; \
	fi

build: deps
	cd $(ROOT) && cargo build --release

$(PK): build

# 2D: a random grain pack, the drainage/imbibition paper's basic model (reduced units:
# spacing 0.5).
$(OUT)/pack2d.h5: $(SAMPLES)/grain_pack_2d.toml | build
	mkdir -p $(OUT)
	$(PK) mesh --packing $< -o $@ --vtk --force
$(OUT)/pack2d-flow/flow.json: $(OUT)/pack2d.h5
	$(PK) flow $< -o $(OUT)/pack2d-flow --force --density 1 --viscosity 0.25 --acceleration 1e-5 --tolerance 1e-3 --vtk

# 3D: a 32^3 crop of the 64^3 voxel random sphere pack, voxel 5 um, walls on the lateral
# faces, water at Re ~ 0.01 (the drive is chosen automatically).
$(OUT)/spheres64.h5: $(SAMPLES)/spheres64.tif | build
	mkdir -p $(OUT)
	$(PK) mesh --image $< --voxel-size 5e-6 --crop 0:32,0:32,0:32 -o $@ --vtk --force
$(OUT)/spheres64-flow/flow.json: $(OUT)/spheres64.h5
	$(PK) flow $< -o $(OUT)/spheres64-flow --force --tolerance 1e-3 --vtk

# 2D drainage demo on the same grain pack with 3 h inlet/outlet buffers (reduced units:
# sigma 5.5, density and viscosity ratio 2, Ca 0.018); 4000 steps only, so not converged.
$(OUT)/pack2d-buffered.h5: $(SAMPLES)/grain_pack_2d_relperm.toml | build
	mkdir -p $(OUT)
	$(PK) mesh --packing $< --buffer 6 --smoothing-ratio 1.6 -o $@ --force
$(OUT)/drain2d/relperm.json: $(OUT)/pack2d-buffered.h5
	$(PK) relperm $< -o $(OUT)/drain2d --force --process drainage --interfacial-tension 5.5 --wetting-density 1 --wetting-viscosity 1 \
		--nonwetting-density 0.5 --nonwetting-viscosity 0.5 --capillary-number 0.018 --max-steps 4000 --vtk

# Fast tier first (the edit loop), then the slow tier (#[ignore = "validation"]).
test: deps
	cd $(ROOT) && cargo test --release
	cd $(ROOT) && cargo test --release -- --ignored

test-fast: deps
	cd $(ROOT) && cargo test --release

test-validation: deps
	cd $(ROOT) && cargo test --release -- --ignored

clean:
	rm -rf $(OUT)
