# Two commands for a newcomer: `make demo` and `make test`. Each sets up the venv,
# installs the project and builds the FMUs first, so a fresh clone needs nothing else.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
FMUS   := build/fmus
SOURCES := $(shell find models fmus -name '*.py' -o -name '*.c' -o -name '*.h' 2>/dev/null)

.PHONY: all venv fmus thirdparty demo test bench long clean

all: test

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,interop]' || { \
	  echo "warning: libcosimpy/ecospy did not install; the libcosim and ecos tests will skip (fail under PNEUSIM_STRICT=1, as in CI)" >&2; \
	  $(PY) -m pip install --quiet -e '.[test]'; }
	touch $@

# The build is reproducible (GUIDs derived from the sources), so rebuilding is cheap and safe.
$(FMUS)/.built: $(STAMP) $(SOURCES)
	$(VENV)/bin/pneusim build --out $(FMUS)
	touch $@

fmus: $(FMUS)/.built

# The hand-written C FMUs that stand for another tool's units (needs gcc).
thirdparty: $(STAMP)
	$(PY) -m examples.thirdparty.build --out build/thirdparty

# The report (with the air budget and where each run left its units' ranges), then
# the guards of one run: the pneumatic quarter car asked for a 10 ms step.
demo: fmus
	$(VENV)/bin/pneusim paper --out out/paper
	$(VENV)/bin/cosim run examples/quarter_car_pneumatic.ssd --step 0.01 --stop 1 \
	  --out out/demo/coarse_step.csv

# One BLAS thread per test worker: two workers on two cores, and OpenBLAS threads on
# small matrices only contend (expm of 5x5 measured 4-100x slower under load).
test: fmus
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -n 2 -q tests

bench: fmus
	$(PY) -m benchmarks.run --out out/bench

# The long-run matrix of the pneumatic systems (60 s each; the suite runs two of them).
long: fmus
	OPENBLAS_NUM_THREADS=1 $(PY) -m examples.long_runs --out out/long

clean:
	rm -rf build out $(VENV)
