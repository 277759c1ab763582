# satloc: the README's two commands (make demo, make test) and the other targets of
# DESIGN §8. Everything builds under build/; generated data goes to data/, results to
# results/ (both git-ignored).
SHELL := /bin/bash
.DEFAULT_GOAL := build

.PHONY: setup build test demo bench dataset faults fuzz clean

setup:
	@tools/setup.sh

build: setup
	@tools/build.sh

test: build
	@tools/run_tests.sh

# The demo drive (data/demo, made once), localized into results/demo/, and its summary.
demo: build
	@tools/demo.sh

# The benchmarks of DESIGN §9 (results/bench/*.json); BENCH="stereo vo" runs only those;
# QUICK=1 skips every paper_2km run; SATLOC_DATA=DIR reads the drives from DIR/<preset>.
bench: build
	@QUICK=$(QUICK) tools/bench.sh $(BENCH)

# A simulated drive: make dataset PRESET=ci_small|demo|paper_2km|urban [OUT=folder]
# (default data/<PRESET>, written through <OUT>.partial).
dataset: build
	@tools/dataset.sh "$(PRESET)" $(OUT)

# The fault suite (TESTING.md): every fault injected into a running chain on data/ci_small
# (and data/demo), results in results/faults/; FAULTS="name ..." runs only those.
faults: build
	@FAULTS="$(FAULTS)" QUICK=$(QUICK) tools/faults.sh

# The fuzzing harnesses of test/fuzz (not part of test or CI): FUZZ_SECONDS per target
# (default 60), FUZZ_TARGETS="map_bundle ..." to run only those; results/fuzz/fuzz.json.
fuzz: setup
	@FUZZ_SECONDS=$(FUZZ_SECONDS) tools/fuzz.sh $(FUZZ_TARGETS)

clean:
	rm -rf build
