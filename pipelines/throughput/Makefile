# Cost per step against particle count: body-force slits from 10^4 to 10^6 fluid particles in
# 2D and 3D, through examples/throughput (the flow solver's time step, no I/O).
#   make -C pipelines/throughput          # build, run, write out/throughput.csv and print the table
#   THREADS=1 make -C pipelines/throughput
ROOT    := $(abspath $(CURDIR)/../..)
THREADS ?= 2
OUT     := $(CURDIR)/out

.PHONY: all clean
all:
	cd $(ROOT) && cargo build --release --example throughput
	mkdir -p $(OUT)
	RAYON_NUM_THREADS=$(THREADS) python3 $(CURDIR)/run.py $(ROOT)/target/release/examples/throughput $(OUT)/throughput-$(THREADS)t.csv

clean:
	rm -rf $(OUT)
