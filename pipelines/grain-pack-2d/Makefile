# The drainage/imbibition paper's basic model (2D random grain pack 90 x 30 + 3 h buffers = 96 x 30, spacing 0.5,
# phi ~ 0.62) through porekit relperm: drainage (130 deg) and imbibition (50 deg) at the same
# drive, and drainage at twice the drive. As in the paper, the invading fluid is always the
# heavier aqueous phase ("water": rho 1, mu 1) and the resident one the lighter ("oil":
# rho 0.5, mu 0.5); the contact angle is water's, so water is the non-wetting phase in
# drainage and the wetting phase in imbibition. Reduced units, sigma 5.5.
# 50 000 steps each by default, as the paper's figures show; the table in the docs is from
# STEPS=100000 (docs/validation.md, *Grain-pack drainage and imbibition*).
#   make -j3 -C pipelines/grain-pack-2d      # the three runs in parallel (one thread each), then the table
#   make -C pipelines/grain-pack-2d table    # reprint the table
#   make -C pipelines/grain-pack-2d cost     # two-phase step cost against single phase (interleaved)
ROOT  := $(abspath $(CURDIR)/../..)
PK    := $(ROOT)/target/release/porekit
OUT   := $(CURDIR)/out
STEPS ?= 50000
# Single-phase permeability of the section (between the buffers), measured by porekit relperm
# on this scene (reduced units); passed so the three runs do not each measure it again.
K     ?= 0.27074
G     ?= 0.5887
WATER_WETS  := --interfacial-tension 5.5 --wetting-density 1 --wetting-viscosity 1 --nonwetting-density 0.5 --nonwetting-viscosity 0.5
OIL_WETS    := --interfacial-tension 5.5 --wetting-density 0.5 --wetting-viscosity 0.5 --nonwetting-density 1 --nonwetting-viscosity 1
RUN   = $(PK) --threads 1 relperm $(OUT)/pack.h5 --force --permeability $(K) --max-steps $(STEPS)

# The cost comparison: threads, steps per run, interleaved repetitions.
COST_THREADS ?= 2
COST_STEPS   ?= 1000
COST_REPS    ?= 7

.PHONY: all table cost clean
all: $(OUT)/drain/relperm.json $(OUT)/imb/relperm.json $(OUT)/drain2g/relperm.json
	@$(MAKE) --no-print-directory table

$(PK):
	cd $(ROOT) && cargo build --release

$(OUT)/pack.h5: $(ROOT)/samples/grain_pack_2d_relperm.toml | $(PK)
	mkdir -p $(OUT)
	$(PK) mesh --packing $< --buffer 6 --smoothing-ratio 1.6 -o $@ --force

$(OUT)/drain/relperm.json: $(OUT)/pack.h5
	$(RUN) $(OIL_WETS) -o $(OUT)/drain --process drainage --acceleration $(G)
$(OUT)/imb/relperm.json: $(OUT)/pack.h5
	$(RUN) $(WATER_WETS) -o $(OUT)/imb --process imbibition --acceleration $(G)
$(OUT)/drain2g/relperm.json: $(OUT)/pack.h5
	$(RUN) $(OIL_WETS) -o $(OUT)/drain2g --process drainage --acceleration $$(python3 -c "print(2*$(G))")

table:
	@python3 $(CURDIR)/table.py $(OUT)

cost: $(OUT)/pack.h5
	python3 $(CURDIR)/cost.py $(PK) $< $(OUT) $(COST_THREADS) $(COST_STEPS) $(COST_REPS) $(K) $(G) $(OIL_WETS)

clean:
	rm -rf $(OUT)
