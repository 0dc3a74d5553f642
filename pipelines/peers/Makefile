# porekit vs LAMMPS SPH on the same body-force slit (2D 200x40, 3D 40x20x20), side by side.
#   make            == make compare: install LAMMPS if missing, build porekit, run both codes
#                      interleaved (REPS repetitions of each configuration), print the table
#   make lammps     LAMMPS runs only        make porekit   porekit runs only
#   make long       long accuracy runs (both codes, concurrently)
#   make table      reprint the table from out/results.json
# Outputs (logs, flow.json, results*.json) go to out/ (git-ignored).
PY         ?= python3
LMP_PREFIX ?= /tmp/lmp
REPS       ?= 3
ROOT       := $(abspath ../..)
export LMP_PREFIX

.PHONY: compare lammps porekit long lammps-install porekit-build table clean

compare: lammps-install porekit-build
	$(PY) run.py compare --reps $(REPS)

lammps: lammps-install
	$(PY) run.py lammps --reps $(REPS)

porekit: porekit-build
	$(PY) run.py porekit --reps $(REPS)

# long accuracy runs (2D 60000 steps, 3D 15000 steps, both codes, 4 jobs at once; ~15-20 min)
long: lammps-install porekit-build
	$(PY) run.py long

lammps-install: $(LMP_PREFIX)/bin/lmp

$(LMP_PREFIX)/bin/lmp:
	python3 -m venv $(LMP_PREFIX)
	$(LMP_PREFIX)/bin/pip install lammps mpich numpy

porekit-build:
	cd $(ROOT) && cargo build --release

table:
	$(PY) run.py table

clean:
	rm -rf out
