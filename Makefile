# Everything a fresh machine needs: `make experiment` and `make test` create .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
SOURCES := $(shell find fjedr_ros params urdf scripts -type f -not -name '*.pyc') setup.py setup.cfg package.xml
# make experiment RIG=emulator: the same experiment through hardware_bridge and the device emulator;
# RIG=firmware: through hardware_bridge and the reference firmware on simavr (docs/firmware.md)
RIG ?= simulator
ifndef RESULTS
RESULTS := results/$(shell date +%Y%m%d-%H%M%S)
endif

.PHONY: experiment study test check docs clean venv system-packages firmware native

venv: $(VENV)/.installed

$(VENV)/.requirements: requirements.txt tools/activate_ament.sh
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	# `source .venv/bin/activate` also makes the venv an ament prefix, so ROS tools find the package
	grep -q activate_ament $(VENV)/bin/activate || cat tools/activate_ament.sh >> $(VENV)/bin/activate
	touch $@

# The interface package msg_defs/ (fjedr_msgs), built with ament_cmake + rosidl into the venv.
$(VENV)/.interfaces: $(VENV)/.requirements $(shell find msg_defs -type f) tools/build_interfaces.py
	$(PY) tools/build_interfaces.py
	touch $@

# A real (non-editable) install, so share/fjedr_ros and the console scripts are laid out as a user gets them.
$(VENV)/.installed: $(VENV)/.interfaces $(SOURCES)
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation --force-reinstall .
	rm -rf build fjedr_ros.egg-info
	touch $@

# The paper's experiment over the ROS graph, recorded; then Table 1 and Figures 4-11 from the bags
# A degraded run (exit 3, its reasons printed) still gets its report; make then exits 3 too.
experiment: $(VENV)/.installed $(if $(filter firmware,$(RIG)),firmware)
	@status=0; \
	$(VENV)/bin/fjedr-experiment --rig $(RIG) --out $(RESULTS) || status=$$?; \
	if [ $$status -eq 0 ] || [ $$status -eq 3 ]; then \
	  $(VENV)/bin/fjedr-report $(RESULTS)/bags/* --out $(RESULTS) --allow-degraded || status=$$?; \
	  echo "make experiment: bags, Table 1 and Figures 4-11 in $(RESULTS)/"; \
	fi; \
	exit $$status

# The example robustness study (docs/scaling_out.md): 2 x 2000 runs on a local Dask cluster, and its pictures
study: $(VENV)/.installed
	PATH=$(abspath $(VENV))/bin:$$PATH examples/robustness_study.sh $(RESULTS)/robustness_study

# Debian's packages some tests need (tools/system_packages.sh says which), where root can install them
system-packages:
	@tools/system_packages.sh

# The reference firmware (firmware/build/fjedr_board.elf and .hex) and its simavr harness
firmware: system-packages
	$(MAKE) -C firmware

# An arm's compiled control period (fjedr_ros/core/native), built into the user's cache ahead of
# the tests (which would otherwise build it in their first arm); where it cannot be built it says
# why, and arms take the Python path
native: $(VENV)/.installed system-packages
	-$(PY) -m fjedr_ros.core.native

# The whole suite (CI's), on three workers: the tests on the wall clock (marked realtime) one after
# another on one of them, beside the rest, each other file whole on one worker (test/conftest.py
# groups them); each test process has its own ROS domain (test/graph.py). The real-time tests are
# judged by what their run did (its samples and stamps, replays), so they hold on a loaded
# machine: the other two workers load it. -rs: every skip says why. JUNIT=PREFIX writes the report
# to PREFIX.xml (bench/test_times.py reads it).
test: $(VENV)/.installed system-packages native
	$(PY) -m pytest -rs -n 3 --dist loadgroup --no-loadscope-reorder $(if $(JUNIT),--junitxml=$(JUNIT).xml) $(PYTEST_ARGS) test

# The fast tier, for development: everything not marked slow (the core, the pins, one run of each
# graph path), on both cores test by test (no file's tests are long enough to want one worker, and a
# file per worker left one idle for half a minute), under 3 minutes
check: $(VENV)/.installed native
	$(PY) -m pytest -rs -n 2 --dist load -m "not slow" $(if $(JUNIT),--junitxml=$(JUNIT).check.xml) $(PYTEST_ARGS) test

docs: $(VENV)/.installed
	$(PY) docs/make_docs.py

clean:
	rm -rf $(VENV) build *.egg-info results
