# Lattice-Boltzmann (lbmpy, D3Q19/D2Q9 TRT) permeability next to porekit on generated rock images.
#   make -C pipelines/lbm            # == make lbm: venv, images, LBM on the 64^3 images and the 2D image
#   make -C pipelines/lbm check      # plane-Poiseuille slit checks of lbm.py (2D and 3D)
#   make -C pipelines/lbm refine     # grid refinement R = 1, 2, 3 on the 2D image and a 32^3 crop,
#                                    #   R = 1, 2 on blobs64 (extrapolated with the crop's order)
#   make -C pipelines/lbm refine-smooth  # the same on porekit's smoothed surface: R = 1..4 (2D),
#                                    #   R = 1..3 on the 32^3 crop
#   make -C pipelines/lbm resolution     # porekit at 1, 4, 9, 16 particles per pixel (2D disks)
#                                    #   and 1, 8, 27 per voxel and h/dx 1.0-1.5 (32^3 crop), beside the refined LBM
#   make -C pipelines/lbm probe192   # time 200 steps of R = 3 on blobs64 (192^3)
#   make -C pipelines/lbm compare POREKIT_FLAGS="--solver steady"   # porekit vs LBM, alternating
#   make -C pipelines/lbm compare128 # the same on blobs128 -> out/compare128 (about 12 min)
#   make -C pipelines/lbm images256  # optional 256^3 images (LBM only; do not run porekit on them)
PY        ?= python3.11
VENV      := $(CURDIR)/.venv
VPY       := $(VENV)/bin/python
OUT       := $(CURDIR)/out
IMG       := $(OUT)/images
ROOT      := $(abspath $(CURDIR)/../..)
PK        := $(ROOT)/target/release/porekit
NICE      ?= nice -n 10
LBM_THREADS ?= 1
IMAGES    ?= blobs64,spheres64,disks2d
COMPARE_IMAGES ?= blobs64,spheres64,disks2d,blobs64c32
POREKIT_FLAGS ?=
POREKIT_THREADS ?= 2
TIMEOUT   ?= 600
COMPARE_ARGS ?=

.PHONY: all venv images images256 check lbm refine refine-smooth resolution probe192 compare compare128 clean distclean
all: lbm

$(VENV)/.stamp: requirements.txt
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install -q -r requirements.txt
	touch $@
venv: $(VENV)/.stamp

$(IMG)/.stamp: images.py $(VENV)/.stamp
	$(NICE) $(VPY) images.py --sizes 64,128 --out $(IMG)
	touch $@
images: $(IMG)/.stamp

images256: $(VENV)/.stamp
	$(NICE) $(VPY) images.py --sizes 256 --out $(IMG)

# Plane Poiseuille: a channel of W pore rows between solid rows, periodic, body force along x.
# Half-way bounce-back + TRT magic 3/16 is exact at the nodes, so the voxel-summed k is
# (W^2 + 1/2)/12 * porosity; check.py fails if that is off by more than 1e-6 (relative) or if
# tau = 0.8 and tau = 1.0 differ, and reports the error against W^2/12 * porosity.
check: $(VENV)/.stamp
	mkdir -p $(OUT)/check
	$(NICE) $(VPY) check.py --out $(OUT)/check

lbm: $(IMG)/.stamp
	$(NICE) $(VPY) run_lbm.py --images $(IMAGES) --threads $(LBM_THREADS) --out $(OUT)/lbm

refine: $(IMG)/.stamp
	$(NICE) $(VPY) refine.py --image $(IMG)/disks2d.npy --levels 1,2,3 --threads $(LBM_THREADS) --out $(OUT)/lbm
	$(NICE) $(VPY) refine.py --image $(IMG)/blobs64c32.npy --levels 1,2,3 --threads $(LBM_THREADS) --out $(OUT)/lbm
	$(NICE) $(VPY) refine.py --image $(IMG)/blobs64.npy --levels 1,2 --reuse --threads $(LBM_THREADS) --out $(OUT)/lbm \
		--order-from $(OUT)/lbm/refine-blobs64c32.json

# The same refinement on the surface porekit's particles see (the zero of the interpolated
# signed distance), to tell porekit's discretisation error from the choice of surface.
refine-smooth: $(IMG)/.stamp
	$(NICE) $(VPY) refine.py --image $(IMG)/disks2d.npy --levels 1,2,3,4 --surface smooth --threads $(LBM_THREADS) --out $(OUT)/lbm
	$(NICE) $(VPY) refine.py --image $(IMG)/blobs64c32.npy --levels 1,2,3 --surface smooth --threads $(LBM_THREADS) --out $(OUT)/lbm

# porekit against its own resolution, beside whatever refine / refine-smooth levels exist.
resolution: $(IMG)/.stamp | $(PK)
	$(NICE) $(VPY) resolution.py --image $(IMG)/disks2d.npy --ppv 1,4,9,16 --porekit $(PK) \
		--threads $(POREKIT_THREADS) --out $(OUT)
	$(NICE) $(VPY) resolution.py --image $(IMG)/blobs64c32.npy --ppv 1,8,27 --ratios 1.0,1.1,1.2,1.5 --porekit $(PK) \
		--threads $(POREKIT_THREADS) --out $(OUT)

# Cost of R = 3 on the whole 64^3 image (192^3 lattice): 200 steps only, for the time per step.
probe192: $(IMG)/.stamp
	$(NICE) $(VPY) lbm.py $(IMG)/blobs64.npy --refine 3 --max-steps 200 --check 100 --tol 0 \
		--threads $(LBM_THREADS) --json $(OUT)/lbm/probe-blobs64_r3.json --quiet

$(PK):
	cd $(ROOT) && cargo build --release

compare: $(IMG)/.stamp | $(PK)
	$(NICE) $(VPY) compare.py --images $(COMPARE_IMAGES) --porekit $(PK) --threads $(POREKIT_THREADS) \
		--lbm-threads $(LBM_THREADS) --timeout $(TIMEOUT) --porekit-flags "$(POREKIT_FLAGS)" $(COMPARE_ARGS)

compare128: $(IMG)/.stamp | $(PK)
	$(NICE) $(VPY) compare.py --images blobs128 --porekit $(PK) --threads $(POREKIT_THREADS) \
		--lbm-threads $(LBM_THREADS) --timeout $(TIMEOUT) --porekit-flags "$(POREKIT_FLAGS)" \
		--out $(OUT)/compare128 $(COMPARE_ARGS)

clean:
	rm -rf $(OUT)
distclean: clean
	rm -rf $(VENV)
