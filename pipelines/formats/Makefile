# VTK's own reader for porekit's grid exports (tests/export_cli.rs uses the venv when present).
#   make -C pipelines/formats venv    # numpy + vtk, pinned in requirements.txt
PY    ?= python3.11
VENV  := $(CURDIR)/.venv

.PHONY: venv clean
venv: $(VENV)/.stamp
$(VENV)/.stamp: requirements.txt
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install -q -r requirements.txt
	touch $@

clean:
	rm -rf $(VENV)
